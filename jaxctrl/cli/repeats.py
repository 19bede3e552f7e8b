"""`jaxctrl tune --repeats K`: K seeds of every tuner, each tuner's seeds in one vmapped batch
(`tune.run_repeats`), with the median and IQR of the best cost, the evaluations to reach the
median of all best costs, and a paired Wilcoxon signed-rank test of every tuner against the
first over the same seeds (`stats.wilcoxon`). Writes DIR/repeats.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def cmd_repeats(args, objective, tuners) -> int:
    import jax

    from .. import stats, tune

    keys = jax.random.split(jax.random.key(args.seed), args.repeats)
    runs = {name: tune.run_repeats(tuner, objective, keys, args.budget // tuner.population_size(objective.dim))
            for name, tuner in tuners.items()}
    target = float(np.median(np.concatenate([r.best_costs for r in runs.values()])))
    for r in runs.values():  # one target for all: the evaluations compare across tuners
        r.target, r.evals_to_target = target, r.evals_to(target)
    first = next(iter(runs))
    payload = {name: r.as_dict() for name, r in runs.items()}
    for name, r in runs.items():
        if name == first:
            continue
        a, b = runs[first].best_costs, r.best_costs
        ok = np.isfinite(a) & np.isfinite(b)
        try:
            test = stats.wilcoxon(np.log(a[ok]), np.log(b[ok])).as_dict()
        except ValueError as err:  # every pair equal, or too few finite pairs
            test = dict(error=str(err))
        payload[name]["wilcoxon_against_" + first] = test
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "repeats.json").write_text(json.dumps(payload, indent=1))
    print(f"| tuner | seeds | median best | IQR | evals to {target:.4g} (median) | run s | compile s | p vs {first} |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, r in runs.items():
        p = payload[name].get(f"wilcoxon_against_{first}", {}).get("p")
        reach = np.median(r.evals_to_target)
        print(f"| {name} | {len(r.best_costs)} | {r.median:.5g} | {r.iqr:.3g} | "
              f"{reach:.0f} | {r.wall_s:.2f} | {r.compile_s:.2f} | {'-' if p is None else f'{p:.3g}'} |")
    print(f"wrote {out}/repeats.json")
    return 0
