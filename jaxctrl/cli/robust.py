"""`jaxctrl tune --uncertainty REL ...`: the held-out check of a robust tuning.

The tuned gains are re-evaluated on a fresh sample of plants (seed + 10000, never used for
tuning) at every disturbance level, and the distribution of their costs is written to
DIR/robustness.json (per tuner: "held_out_costs", one per sampled plant and level, with their
median, IQR and maximum) and drawn as box plots in DIR/robustness.png.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

HELD_OUT_SEED_OFFSET = 10_000


def held_out_costs(objective, theta) -> np.ndarray:
    import equinox as eqx

    return np.asarray(eqx.filter_jit(lambda o, t: o.per_scenario(t))(objective, np.asarray(theta)))


def held_out_args(args) -> argparse.Namespace:
    """The command's arguments with the held-out plants' seed (and no step rule: the costs
    reported are the plants' own)."""
    held = argparse.Namespace(**vars(args))
    held.seed = args.seed + HELD_OUT_SEED_OFFSET
    held.resolve_steps = False
    return held


def write_robustness(args, fresh, results, out) -> dict:
    """`fresh`: the objective of `held_out_args(args)` (the same batch on new plants)."""
    held = held_out_args(args)
    report = dict(uncertainty=args.uncertainty, n_uncertain=args.n_uncertain if args.uncertainty else 0,
                  disturbance_levels=(None if args.disturbance_levels is None else
                                      [float(v) for v in args.disturbance_levels.split(",")]),
                  aggregate=args.aggregate, held_out_seed=held.seed, tuners={})
    for name, r in results.items():
        costs = held_out_costs(fresh, r.best_theta)
        finite = costs[np.isfinite(costs)]
        q1, med, q3 = (np.percentile(finite, [25, 50, 75]) if finite.size else (np.inf,) * 3)
        report["tuners"][name] = dict(held_out_costs=costs.tolist(), tuned_cost=r.best_cost,
                                      median=float(med), iqr=float(q3 - q1),
                                      max=float(costs.max()), n_diverged=int(np.sum(~np.isfinite(costs))))
    (out / "robustness.json").write_text(json.dumps(report, indent=1))
    _plot(report, out / "robustness.png")
    print(f"held-out plants ({fresh.n_scenarios} per tuner, seed {held.seed}): "
          + ", ".join(f"{n} median {t['median']:.4g} max {t['max']:.4g}"
                      for n, t in report["tuners"].items()))
    return report


def _plot(report, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["tuners"])
    data = [np.asarray(report["tuners"][n]["held_out_costs"], float) for n in names]
    data = [d[np.isfinite(d)] for d in data]
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    ax.boxplot(data, tick_labels=names, showmeans=True)
    ax.set_yscale("log")
    ax.set_ylabel("cost on held-out plants")
    ax.set_title(f"robustness: +-{100 * report['uncertainty']:g} % parameters, fresh sample")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
