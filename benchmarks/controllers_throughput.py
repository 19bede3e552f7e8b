"""Per-controller throughput: rollouts/s of a vmapped batch on the controller's thesis scenario.

For every registered controller: a batch of `--batch` rollouts (default 256) with gains spread
+-20 % around the defaults, RK4 at the scenario's dt over `--t1` s, ISTE per rollout; compile
time reported apart from run time (best of `--repeats`). Writes JSON.

    python benchmarks/controllers_throughput.py [--batch 256] [--t1 0.2] [--only smc,nnbsmc]
                                               [--out benchmarks/results/controllers_throughput.json]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxctrl

from _common import machine, write_results  # benchmarks/ is the script's folder

scenario_of = jaxctrl.controllers.thesis_scenario


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--t1", type=float, default=0.2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--only", default="")
    parser.add_argument("--out", default="benchmarks/results/controllers_throughput.json")
    args = parser.parse_args()
    names = [n for n in (args.only.split(",") if args.only else jaxctrl.controllers.names()) if n != "zero"]
    rng = np.random.default_rng(0)
    results = dict(benchmark="controllers_throughput", batch=args.batch, t1=args.t1,
                   machine=machine(),
                   controllers={})
    for name in names:
        scn = jaxctrl.scenarios.make(scenario_of(name), t1=args.t1)
        gain_names = jaxctrl.controllers.gain_names(name)
        defaults = jaxctrl.controllers.defaults(name, scn.plant)

        def cost(values):
            ctrl = jaxctrl.controllers.make(name, scn.plant, **dict(zip(gain_names, values)))
            traj = jaxctrl.simulate(scn, ctrl, save_every=10)
            return jnp.where(traj.ok, jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error)), jnp.inf)

        values = [jnp.asarray(np.asarray(defaults[g], dtype=float) * np.ones(scn.n_dof)
                              * rng.uniform(0.8, 1.2, (args.batch, scn.n_dof))) for g in gain_names]
        if name in ("tsmc", "btsmc", "ibtsmc") or name.endswith("tsmc"):
            # keep 1 < omega1 / omega2 < 2: do not perturb the exponents
            values = [jnp.full((args.batch, scn.n_dof), float(np.mean(defaults[g])))
                      if g.startswith("omega") else v for g, v in zip(gain_names, values)]
        batched = jax.jit(jax.vmap(cost), compiler_options=jaxctrl.compiler_options())
        start = time.perf_counter()
        compiled = batched.lower(values).compile()
        compile_s = time.perf_counter() - start
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            costs = compiled(values)
            costs.block_until_ready()
            times.append(time.perf_counter() - start)
        run_s = min(times)
        row = dict(scenario=scn.name, n_steps=scn.n_steps, compile_s=compile_s, run_s=run_s,
                   rollouts_per_s=args.batch / run_s,
                   particle_steps_per_s=args.batch * scn.n_steps / run_s,
                   n_diverged=int(np.sum(~np.isfinite(np.asarray(costs)))))
        results["controllers"][name] = row
        print(f"{name:11s} {scn.name:15s} compile {compile_s:6.2f} s  run {run_s:7.3f} s  "
              f"{row['rollouts_per_s']:8.1f} rollouts/s  {row['particle_steps_per_s'] / 1e6:6.2f} M p-s/s  "
              f"diverged {row['n_diverged']}")
    out = write_results(results, args.out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
