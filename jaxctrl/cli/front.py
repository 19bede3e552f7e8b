"""`jaxctrl tune --cost a,b`: the trade-off front of two or more costs (`tune.pareto`).

Writes DIR/front.json (the points, the weights, the marked gain sets), DIR/front.csv (one row
per non-dominated point: a column per cost, named as in --cost, and a column per gain) and
DIR/front.png (the front, with the thesis's printed gains and each registered gain set
marked).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def marked_points(objective, controller: str) -> dict:
    """{label: (costs, theta)} of the registered gain sets on the objective ("thesis" is the
    printed one), their costs without constraints or the step rule; a set the controller
    lacks or that diverges is left out."""
    import dataclasses

    from .. import controllers
    from ..controllers._registry import GAIN_SETS
    from ..tune import _space

    import jax

    plant = jax.tree_util.tree_map(lambda x: x[0], objective.scenarios).plant
    plain = dataclasses.replace(objective, constraints=(), resolve_steps=None)
    out = {}
    for gains in GAIN_SETS:
        try:
            module = controllers.make(controller, plant, gains=gains)
        except (ValueError, AttributeError):
            continue
        theta = np.asarray(_space.starting_values(objective.parameters, module), dtype=float)
        costs = np.asarray(plain(theta), dtype=float)
        if np.all(np.isfinite(costs)):
            out["thesis (printed)" if gains == "thesis" else gains] = (costs, theta)
    return out


def plot(front, marks, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = front.cost_names[:2]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(front.costs[:, 0], front.costs[:, 1], "o-", ms=4, label=f"front ({len(front.costs)} points)")
    lo, hi = front.costs[:, :2].min(axis=0), front.costs[:, :2].max(axis=0)
    near = lambda c: np.all(c[:2] <= 100 * hi) and np.all(c[:2] >= lo / 100)  # noqa: E731
    for (label, (costs, _)), marker in zip(marks.items(), "s^Dv"):
        if near(costs):
            ax.plot(costs[0], costs[1], marker, ms=8, label=label)
        else:  # far off the front: named, not drawn (it would squash the front to a dot)
            ax.plot([], [], marker, ms=8, label=f"{label}: off the axes at ({costs[0]:.3g}, {costs[1]:.3g})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.set_title(f"{a} against {b}: the non-dominated gains")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def cmd_front(args, objective, tuner_name, tuner, usage_error) -> int:
    import jax

    from .. import tune
    from ..tabular import write_csv

    if args.weights < 2:
        raise usage_error(f"--weights must be an integer >= 2, got {args.weights}")
    size = tuner.population_size(objective.dim)
    if args.budget < size:
        raise usage_error(f"--budget {args.budget} is below one iteration of {tuner_name} ({size} evaluations)")
    front = tune.pareto(objective, tuner, jax.random.key(args.seed), n_iters=args.budget // size,
                        n_weights=args.weights)
    marks = marked_points(objective, args.controller)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    payload = front.as_dict()
    payload["tuner"] = tuner_name
    payload["marked"] = {k: dict(costs=c.tolist(), theta=t.tolist()) for k, (c, t) in marks.items()}
    (out / "front.json").write_text(json.dumps(payload, indent=1))
    write_csv(front.records(), out / "front.csv")
    plot(front, marks, out / "front.png")
    names = front.cost_names
    print(f"| {' | '.join(names)} | {' | '.join(objective.params)} |")
    print("|" + " --- |" * (len(names) + len(objective.params)))
    for row in front.records():
        print("| " + " | ".join(f"{v:.4g}" if math.isfinite(v) else "nan" for v in row.values()) + " |")
    print(f"{len(front.costs)} non-dominated points of {front.n_evals} evaluations "
          f"({front.n_infeasible} infeasible, {front.n_diverged} diverged); "
          f"run {front.wall_s:.2f} s, compile {front.compile_s:.2f} s")
    print(f"wrote {out}/front.json, front.csv, front.png")
    return 0
