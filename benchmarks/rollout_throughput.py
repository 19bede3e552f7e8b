"""Rollout throughput: jaxctrl (one rollout and vmapped batches) against SciPy and NumPy.

The closed loop is the thesis's `two_link_ch3` (2-DOF arm (3.24), computed-torque PID (2.1)-(2.2),
10 % step disturbance at 1 s, q_d = [sin t, cos t]) with RK4 at dt, each rollout reduced to its
ISTE cost (samples every `--save-every` steps). Baselines written here for the same loop:
- a SciPy `solve_ivp` (RK45) loop over rollouts, one at a time;
- a NumPy batch-vectorised RK4 over all rollouts at once (the same steps as jaxctrl).
Compile time is reported apart from run time (best of `--repeats`); ratios are taken in this run.

    python benchmarks/rollout_throughput.py [--t1 1.0] [--dt 1e-3] [--sizes 1,16,256,1024,4096]
                                           [--out benchmarks/results/rollout_throughput.json]
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxctrl

try:
    from benchmarks import _two_link_numpy as ref
    from benchmarks._common import machine, write_results
except ImportError:  # run as a script from benchmarks/
    import _two_link_numpy as ref
    from _common import machine, write_results

# 10 % of 8000 N m from t_step; off the time grid so that both integrators see the same stages
STEP, T_STEP = 800.0, 1.0 + 1e-7
Q0 = (0.2, 0.8)  # off the reference (q_d(0) = [0, 1]) so that the cost is not round-off


def _y0(n):
    y = np.zeros((n, 6)); y[:, 0:2] = Q0; y[:, 2] = 1.0
    return y


def numpy_rk4_costs(kp, ki, kd, t1, dt, save_every):
    return ref.rk4_iste("pid", dict(Kp=kp, Ki=ki, Kd=kd), _y0(kp.shape[0]), t1, dt, save_every,
                        STEP, T_STEP)


def scipy_cost(kp, ki, kd, t1, dt, save_every):
    return ref.scipy_iste("pid", dict(Kp=kp, Ki=ki, Kd=kd), _y0(1)[0], t1, dt, save_every,
                          STEP, T_STEP)


def jax_cost_fn(scenario, save_every, batched=True):
    def cost(kp, ki, kd):
        ctrl = jaxctrl.controllers.PID(model=scenario.plant, Kp=kp, Ki=ki, Kd=kd)
        traj = jaxctrl.simulate(scenario, ctrl, save_every=save_every, batched=batched)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))
    return cost


def best_time(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter(); out = fn(); jax.block_until_ready(out)
        times.append(time.perf_counter() - start)
    return min(times), out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--t1", type=float, default=1.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--save-every", type=int, default=10)
    parser.add_argument("--sizes", default="1,16,256,1024,4096")
    parser.add_argument("--scipy-rollouts", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default="benchmarks/results/rollout_throughput.json")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    n_steps = int(round(args.t1 / args.dt))
    step = jaxctrl.disturbances.StepDisturbance([STEP, STEP], t_step=T_STEP)
    scenario = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1, dt=args.dt, disturbance=step,
                                        q0=list(Q0))
    cost = jax_cost_fn(scenario, args.save_every)
    rng = np.random.default_rng(0)
    results = dict(benchmark="rollout_throughput", scenario="two_link_ch3", controller="pid",
                   solver="rk4", t1=args.t1, dt=args.dt, n_steps=n_steps, save_every=args.save_every,
                   machine=machine(),
                   sizes={})

    # SciPy solve_ivp, one rollout at a time
    start = time.perf_counter()
    for _ in range(args.scipy_rollouts):
        scipy_cost(np.array([814.9, 380.2]), np.array([631.5, 427.6]), np.array([745.1, 169.7]),
                   args.t1, args.dt, args.save_every)
    scipy_per_rollout = (time.perf_counter() - start) / args.scipy_rollouts
    results["scipy_solve_ivp_rollouts_per_s"] = 1.0 / scipy_per_rollout

    for n in sizes:
        kp = rng.uniform(300, 900, (n, 2)); ki = rng.uniform(100, 700, (n, 2)); kd = rng.uniform(50, 700, (n, 2))
        jkp, jki, jkd = (jnp.asarray(x) for x in (kp, ki, kd))
        start = time.perf_counter()
        compiled = jax.jit(jax.vmap(cost)).lower(jkp, jki, jkd).compile(jaxctrl.compiler_options())
        compile_s = time.perf_counter() - start
        run_s, jax_costs = best_time(lambda: compiled(jkp, jki, jkd), args.repeats)
        np_s, np_costs = best_time(lambda: numpy_rk4_costs(kp, ki, kd, args.t1, args.dt, args.save_every),
                                   1 if n >= 1024 else args.repeats)
        agree = float(np.max(np.abs(np.asarray(jax_costs) - np_costs) / np.maximum(np.abs(np_costs), 1e-300)))
        row = dict(
            compile_s=compile_s, jaxctrl_run_s=run_s, numpy_rk4_run_s=np_s,
            jaxctrl_rollouts_per_s=n / run_s, numpy_rk4_rollouts_per_s=n / np_s,
            scipy_rollouts_per_s=1.0 / scipy_per_rollout,
            jaxctrl_particle_steps_per_s=n * n_steps / run_s,
            numpy_rk4_particle_steps_per_s=n * n_steps / np_s,
            ratio_vs_numpy_rk4=np_s / run_s, ratio_vs_scipy=(n * scipy_per_rollout) / run_s,
            max_rel_cost_difference_vs_numpy=agree,
        )
        results["sizes"][str(n)] = row
        print(f"N={n:5d}  compile {compile_s:6.2f} s  run {run_s:8.4f} s  "
              f"{row['jaxctrl_particle_steps_per_s'] / 1e6:7.2f} M particle-steps/s  "
              f"(NumPy RK4 {row['numpy_rk4_particle_steps_per_s'] / 1e6:6.2f} M, x{row['ratio_vs_numpy_rk4']:.2f}; "
              f"SciPy x{row['ratio_vs_scipy']:.0f})  cost agreement {agree:.1e}")
    out = write_results(results, args.out)
    print(f"SciPy solve_ivp: {1 / scipy_per_rollout:.2f} rollouts/s; wrote {out}")


if __name__ == "__main__":
    main()
