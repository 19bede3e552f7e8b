"""The gain-scheduling data set as one batched run against sequential tunings, and ANFIS training.

(1) The Ch 3 data set's levels (default the thesis's 115: 110 over 0..11 % and the 5 test
levels) tuned by `jaxctrl.schedule.dataset` (every level's PSO swarm in one vmapped evaluation
per iteration, levels sharded over the devices) against one `jaxctrl.tune.run` per level
(each compiles its own loop: the objective's values are constants of it), same PSO, same keys,
same budget. Reported: compile and run seconds of each, the ratio with compile included and
with compile apart, and the largest difference between the two data sets' gains.
(2) `networks.fit_anfis` on 110 points, 10 gauss2mf MFs, 300 epochs: compile and run seconds.

    python benchmarks/scheduling.py [--levels 115] [--t1 1.5] [--population 10] [--iters 10]
        [--devices N] [--out benchmarks/results/scheduling.json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=115, help="levels (default 115, the thesis's)")
    parser.add_argument("--t1", type=float, default=1.5, help="horizon [s] (thesis 5; default 1.5)")
    parser.add_argument("--population", type=int, default=10)
    parser.add_argument("--iters", type=int, default=10)
    parser.add_argument("--devices", type=int, default=None, help="JAX CPU devices (default: cores)")
    parser.add_argument("--skip-sequential", action="store_true")
    parser.add_argument("--out", default="benchmarks/results/scheduling.json")
    args = parser.parse_args()
    import jax

    jax.config.update("jax_num_cpu_devices", args.devices or os.cpu_count())
    import numpy as np

    import jaxctrl
    from jaxctrl import schedule, tune

    from _common import machine, write_results

    preset = schedule.THESIS_DATASETS["chapter3"]
    train = np.asarray(preset["levels"])
    levels = np.sort(np.concatenate([train, preset["test_levels"]]))
    if args.levels < levels.size:
        levels = levels[np.linspace(0, levels.size - 1, args.levels).round().astype(int)]
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1)
    pso = tune.PSO(n_particles=args.population)
    common = dict(tuner=pso, n_iters=args.iters, seed=0, bounds=preset["bounds"])
    rollouts = levels.size * args.population * args.iters
    print(f"{levels.size} levels x {args.population} particles x {args.iters} iterations = "
          f"{rollouts} rollouts of {scn.n_steps} steps on {len(jax.devices())} device(s)")

    t0 = time.perf_counter()
    ds = schedule.dataset(scn, "pidsmcb", ["K_w", "phi"], levels, progress=False, **common)
    batched_total = time.perf_counter() - t0
    batched = dict(total_s=batched_total, compile_s=ds.provenance["compile_s"],
                   run_s=ds.provenance["run_s"])
    print(f"batched:    {batched_total:7.1f} s total ({batched['compile_s']:.1f} s compile, "
          f"{batched['run_s']:.1f} s run)")
    results = dict(machine=machine(), levels=levels.size, population=args.population,
                   iters=args.iters, t1=args.t1, n_steps=scn.n_steps, rollouts=rollouts,
                   batched=batched)
    if not args.skip_sequential:
        keys = jax.random.split(jax.random.key(0), levels.size)
        t0 = time.perf_counter()
        compile_s = run_s = 0.0
        worst = 0.0
        for i, level in enumerate(levels):
            obj = schedule.objective_at(scn, "pidsmcb", ["K_w", "phi"], level, bounds=preset["bounds"])
            res = tune.run(pso, obj, keys[i], args.iters, progress=False)
            compile_s += res.compile_s
            run_s += res.wall_s
            worst = max(worst, float(np.max(np.abs(np.log(res.best_theta) - np.log(ds.gains[i])))))
            print(f"\rsequential: level {i + 1}/{levels.size}", end="", file=sys.stderr)
        total = time.perf_counter() - t0
        print(file=sys.stderr)
        results["sequential"] = dict(total_s=total, compile_s=compile_s, run_s=run_s)
        results["ratio_total"] = total / batched_total
        results["ratio_run"] = run_s / batched["run_s"]
        results["max_log_gain_difference"] = worst
        print(f"sequential: {total:7.1f} s total ({compile_s:.1f} s compile, {run_s:.1f} s run)")
        print(f"batched is x{results['ratio_total']:.1f} faster with compile, x{results['ratio_run']:.1f} "
              f"on run time alone; largest |log gain| difference {worst:.2g}")

    x = np.asarray(train)[:, None]
    y = np.interp(train, ds.levels, ds.gains[:, 0])  # the tuned K_w at the 110 training levels
    from jaxctrl import networks

    t0 = time.perf_counter()
    networks.fit_anfis(x, np.log(np.asarray(y)), mf="gauss2mf", n_mfs=10, epochs=300)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    networks.fit_anfis(x, np.log(np.asarray(y)) + 1e-3, mf="gauss2mf", n_mfs=10, epochs=300)
    again = time.perf_counter() - t0
    results["anfis"] = dict(points=int(x.shape[0]), n_mfs=10, epochs=300, first_call_s=first,
                            after_compile_s=again)
    print(f"ANFIS 300 epochs, {x.shape[0]} points, 10 gauss2mf: {again:.2f} s after compile "
          f"({first:.2f} s first call)")
    print("wrote", write_results(results, args.out))


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    main()
