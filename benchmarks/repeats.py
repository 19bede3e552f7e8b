"""K seeds and the K weights of a front in one vmapped batch, against K separate tunings.

(1) `tune.run_repeats(PSO, objective, K keys)` against K calls of `tune.run` (the same PSO,
keys and iterations; the first call compiles the loop, the others reuse it). (2) `tune.pareto`
with K weights (ISTE and TV of the same rollouts) against K calls of `tune.pareto(weights=w_i[None])`,
call i minimising weight i's scalarisation sum_k w_ik log J_k alone (the same program with one
weight; each call compiles). Reported: the run seconds (the best of --rounds rounds), the first
round's compile and total seconds, and the ratios separate / batched, on the devices given (run
once with --devices 1 and once with all cores for the two columns of benchmarks/README.md).

    python benchmarks/repeats.py [--k 8] [--population 16] [--iters 30] [--rounds 3] [--t1 1.5]
        [--devices N] [--out benchmarks/results/repeats_p{P}_{D}dev.json]
"""

from __future__ import annotations

import argparse
import os
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, default=8)
    parser.add_argument("--population", type=int, default=16)
    parser.add_argument("--iters", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3, help="best of this many rounds")
    parser.add_argument("--t1", type=float, default=1.5)
    parser.add_argument("--devices", type=int, default=None, help="JAX CPU devices (default: cores)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    import jax

    jax.config.update("jax_num_cpu_devices", args.devices or os.cpu_count())
    import jax.numpy as jnp

    import jaxctrl
    from jaxctrl import tune

    from _common import machine, write_results

    n_dev = len(jax.devices())
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1)
    objective = tune.objective(scn, "smcb", "lam,K_w,phi")
    front_objective = tune.objective(scn, "smcb", "lam,K_w,phi", cost=("iste", "tv"))
    pso = tune.PSO(n_particles=args.population)
    keys = jax.random.split(jax.random.key(0), args.k)

    from jaxctrl.tune.pareto import default_weights

    def timed(calls):
        """The first round's total and compile seconds of calls() (a list of results), and the
        least run seconds of `rounds` rounds."""
        rows = []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            out = calls()
            rows.append(dict(total_s=time.perf_counter() - t0,
                             compile_s=sum(r.compile_s for r in out),
                             run_s=sum(r.wall_s for r in out)))
        return dict(rows[0], run_s=min(r["run_s"] for r in rows)), out

    sep, separate = timed(lambda: [
        tune.run(pso, objective, keys[i], args.iters, progress=False, step_check=False,
                 devices=n_dev) for i in range(args.k)])
    sep_front, _ = timed(lambda: [
        tune.pareto(front_objective, pso, jax.random.key(0), n_iters=args.iters,
                    weights=w[None], devices=n_dev) for w in default_weights(args.k, 2)])
    repeats, (rep,) = timed(lambda: [tune.run_repeats(pso, objective, keys, args.iters,
                                                      devices=n_dev)])
    front_row, (front,) = timed(lambda: [tune.pareto(front_objective, pso, jax.random.key(0),
                                                     n_iters=args.iters, n_weights=args.k,
                                                     devices=n_dev)])
    same = max(abs(r.best_cost - c) / c for r, c in zip(separate, rep.best_costs))
    results = dict(machine=machine(), devices=n_dev, k=args.k, population=args.population,
                   iters=args.iters, t1=args.t1, separate=sep, separate_front=sep_front,
                   rounds=args.rounds, repeats=repeats,
                   front=dict(front_row, points=len(front.costs)),
                   repeats_equal_separate_rel=same)
    for name, base in (("repeats", sep), ("front", sep_front)):
        b = results[name]
        b["ratio_run"] = base["run_s"] / b["run_s"]
        b["ratio_total"] = base["total_s"] / b["total_s"]
        print(f"{name:8s} K={args.k} on {n_dev} device(s): run {b['run_s']:.2f} s against "
              f"{base['run_s']:.2f} s separate ({b['ratio_run']:.2f}x); with compile "
              f"{b['total_s']:.1f} s against {base['total_s']:.1f} s ({b['ratio_total']:.2f}x)")
    print(f"largest relative difference of a seed's best cost, repeats against separate: {same:.2g}")
    from pathlib import Path

    out = args.out or Path(__file__).parent / "results" / f"repeats_p{args.population}_{n_dev}dev.json"
    print("wrote", write_results(results, out))


if __name__ == "__main__":
    main()
