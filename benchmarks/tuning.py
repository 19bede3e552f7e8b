"""Tuning benchmark: jaxctrl's compiled PSO against pyswarms, throughput, gradient cost.

On `smcb` and `pidsmcb` over `two_link_ch3` (ISTE, 5 s at 1e-3 s, the 10 % step at 1 s), in one
process so that every ratio compares runs on the same machine at the same moment:

1. PSO at an equal budget (30 particles x 50 iterations), searching the same log-gain box
   with the same constriction dynamics (pyswarms: w = chi = 0.7298, c1 = c2 = chi * 2.05):
   jaxctrl `tune.PSO` (first run with compilation, then a second run that compiles nothing)
   against pyswarms `GlobalBestPSO` driving (a) a NumPy batch-vectorised RK4 objective and
   (b) a SciPy `solve_ivp` objective (RK45, rtol 1e-6, atol 1e-9: the boundary layers make the
   loop stiff), one rollout per particle, both written in
   `benchmarks/_two_link_numpy.py` for the same plant and law. solve_ivp takes tens of seconds
   per rollout here, so `--scipy-rollouts` rollouts are timed and the 1500 of the budget
   extrapolated (marked as such in the JSON).
2. Throughput: particle-steps/s of one batched objective call against swarm size and horizon,
   float64 and float32, and the fraction of the machine's peak floating-point rate (FLOPs per
   call from XLA's cost analysis; the peak measured here with a large matmul).
3. Gradients: time per value-and-gradient (reverse and forward mode) over time per rollout,
   and best cost against wall time for `tune.Gradient` beside `tune.PSO` at the same budget;
   for one start also forward mode on all devices, the tangents split between them.

    python benchmarks/tuning.py [--host-devices 2] [--sizes 1,16,256,1024,4096,16384]
                                [--sizes-long 256,4096] [--laws smcb,pidsmcb]
                                [--sections pso,throughput,gradient]
                                [--out benchmarks/results/tuning.json]

`--host-devices K` splits the CPU into K JAX devices (XLA_FLAGS, set before jax is imported)
so that the sharded swarm runs on K cores.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def _args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--host-devices", type=int, default=1)
    p.add_argument("--laws", default="smcb,pidsmcb")
    p.add_argument("--particles", type=int, default=30)
    p.add_argument("--iters", type=int, default=50)
    p.add_argument("--scipy-rollouts", type=int, default=3,
                   help="solve_ivp rollouts timed; the 30 x 50 budget is extrapolated from them")
    p.add_argument("--t1", type=float, default=5.0)
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--sizes", default="1,16,256,1024,4096,16384", help="swarm sizes at 1 s")
    p.add_argument("--sizes-long", default="256,4096", help="swarm sizes at --t1 (5 s)")
    p.add_argument("--numpy-sizes", default="4096",
                   help="float64 swarm sizes at 1 s also run through the NumPy batch RK4")
    p.add_argument("--sections", default="pso,throughput,gradient",
                   help="which of pso, throughput, gradient to run")
    p.add_argument("--out", default="benchmarks/results/tuning.json")
    args = p.parse_args()
    args.numpy_sizes = {int(v) for v in args.numpy_sizes.split(",") if v}
    return args


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.host_devices > 1:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                               f" --xla_force_host_platform_device_count={ARGS.host_devices}")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxctrl  # noqa: E402
from jaxctrl import tune  # noqa: E402
import importlib  # noqa: E402

batch_module = importlib.import_module("jaxctrl.tune.batch")

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _two_link_numpy as ref  # noqa: E402
from _common import machine, write_results  # noqa: E402

PARAMS = {"smcb": ["lam", "K_w", "phi"], "pidsmcb": ["Kp", "Ki", "Kd", "K_w", "phi"]}
STEP, T_STEP = 800.0, 1.0
CHI = 0.7298


def _y0(n):
    y = np.zeros((n, 6)); y[:, 1] = 1.0; y[:, 2] = 1.0  # q0 = [0, 1], qd0 = [1, 0]
    return y


def _gains(law, theta):
    return {name: theta[:, i:i + 1] for i, name in enumerate(PARAMS[law])}


def timed(fn):
    start = time.perf_counter()
    out = fn()
    jax.block_until_ready(out)
    return time.perf_counter() - start, out


def pso_comparison(law, args, save_every):
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1, dt=args.dt)
    obj = tune.objective(scn, law, PARAMS[law], cost="iste", save_every=save_every)
    lo, hi = np.asarray(obj.search_lo), np.asarray(obj.search_hi)
    pso = tune.PSO(n_particles=args.particles)
    key = jax.random.key(0)
    first_total, first = timed(lambda: tune.run(pso, obj, key, args.iters, progress=False))
    second_total, second = timed(lambda: tune.run(pso, obj, key, args.iters, progress=False))

    import pyswarms

    options = {"c1": CHI * 2.05, "c2": CHI * 2.05, "w": CHI}

    def numpy_objective(z):
        theta = np.exp(z)
        return ref.rk4_iste(law, _gains(law, theta), _y0(z.shape[0]), args.t1, args.dt,
                            save_every, STEP, T_STEP)

    def scipy_objective(z):
        theta = np.exp(z)
        return np.array([ref.scipy_iste(law, {k: v[0, 0] for k, v in _gains(law, theta[i:i + 1]).items()}, _y0(1)[0], args.t1,
                                        args.dt, save_every, STEP, T_STEP, rtol=1e-6, atol=1e-9)
                         for i in range(z.shape[0])])

    def pyswarms_run(fn, iters):
        opt = pyswarms.single.GlobalBestPSO(n_particles=args.particles, dimensions=lo.size,
                                            options=options, bounds=(lo, hi),
                                            velocity_clamp=(-0.2 * (hi - lo).max(), 0.2 * (hi - lo).max()),
                                            bh_strategy="nearest")
        start = time.perf_counter()
        cost, pos = opt.optimize(fn, iters=iters, verbose=False)
        return time.perf_counter() - start, float(cost), pos

    np.random.seed(0)
    numpy_s, numpy_cost, numpy_pos = pyswarms_run(numpy_objective, args.iters)
    z_probe = np.random.default_rng(1).uniform(lo, hi, (args.scipy_rollouts, lo.size))
    start = time.perf_counter()
    scipy_costs = scipy_objective(z_probe)
    per_rollout = (time.perf_counter() - start) / args.scipy_rollouts
    scipy_full_s = per_rollout * args.particles * args.iters
    # the same gains evaluated by both implementations (agreement of the two objectives)
    check = float(obj.search_cost(jnp.asarray(numpy_pos)))
    row = dict(
        params=PARAMS[law], budget=f"{args.particles} x {args.iters}",
        jaxctrl_first_run_s=first_total, jaxctrl_first_compile_s=first.compile_s,
        jaxctrl_second_run_s=second_total, jaxctrl_second_compile_s=second.compile_s,
        jaxctrl_best_cost=first.best_cost, jaxctrl_best_params=first.best_params,
        pyswarms_numpy_s=numpy_s, pyswarms_numpy_best_cost=numpy_cost,
        pyswarms_numpy_best_cost_in_jaxctrl=check,
        pyswarms_scipy_s_extrapolated=scipy_full_s, scipy_rollouts_timed=args.scipy_rollouts,
        scipy_s_per_rollout=per_rollout,
        scipy_vs_jaxctrl_cost_max_rel_difference=float(np.max(np.abs(
            scipy_costs - np.asarray(jax.vmap(obj.search_cost)(jnp.asarray(z_probe))))
            / np.abs(scipy_costs))),
        speedup_vs_numpy_second_run=numpy_s / second_total,
        speedup_vs_numpy_with_compile=numpy_s / first_total,
        speedup_vs_scipy_second_run=scipy_full_s / second_total,
        devices=first.devices,
    )
    print(f"[{law}] PSO {args.particles}x{args.iters}: jaxctrl {first_total:.2f} s first "
          f"(compile {first.compile_s:.2f} s), {second_total:.2f} s second; best {first.best_cost:.5g}\n"
          f"        pyswarms+NumPy {numpy_s:.2f} s best {numpy_cost:.5g} (x{row['speedup_vs_numpy_second_run']:.1f} "
          f"second run, x{row['speedup_vs_numpy_with_compile']:.1f} with compile); "
          f"pyswarms+SciPy {scipy_full_s:.0f} s (extrapolated from {args.scipy_rollouts} rollouts, "
          f"x{row['speedup_vs_scipy_second_run']:.0f})")
    return row, obj


def machine_peak(dtype):
    n = 2048
    a = jnp.ones((n, n), dtype)
    f = jax.jit(lambda x: x @ x)
    f(a).block_until_ready()
    best = min(timed(lambda: f(a))[0] for _ in range(3))
    return 2 * n**3 / best


def vector_field_flops(obj, n=64):
    """FLOPs of one closed-loop vector-field evaluation per particle, from XLA's cost analysis.

    XLA's analysis counts a loop body once, whatever its trip count, so the rollout's own count
    is useless; an RK4 step is 4 evaluations (plus a few axpys, ignored)."""
    from jaxctrl.closed_loop import vector_field as _closed_loop

    scn = jax.tree_util.tree_map(lambda x: x[0], obj.scenarios)
    ctrl = obj.controller_for(obj.decode(obj.z0))
    y0 = (scn.plant.initial_state(scn.q0, scn.qd0), ctrl.init(scn))
    ys = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + a.shape), y0)
    f = jax.jit(jax.vmap(lambda y: _closed_loop(jnp.asarray(1.5, y[0][0].dtype), y, (scn, ctrl))))
    cost = f.lower(ys).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost["flops"]) / n, float(cost.get("transcendentals", 0.0)) / n


def throughput(args, save_every, plan):
    rows = []
    peaks = {"float64": machine_peak(jnp.float64), "float32": machine_peak(jnp.float32)}
    for horizon, sizes in plan:
        scn = jaxctrl.scenarios.make("two_link_ch3", t1=horizon, dt=args.dt)
        for dtype in (jnp.float64, jnp.float32):
            obj = tune.objective(scn, "pidsmcb", PARAMS["pidsmcb"], save_every=save_every, dtype=dtype)
            vf, vt = vector_field_flops(obj)
            vf_flops = {jnp.dtype(dtype).name: vf}
            print(f"vector field: {vf:.0f} flops, {vt:.0f} transcendentals per evaluation "
                  f"({jnp.dtype(dtype).name}); RK4 step = 4 evaluations")
            rng = np.random.default_rng(0)
            for n in sizes:
                z = rng.uniform(np.asarray(obj.search_lo), np.asarray(obj.search_hi), (n, obj.dim))
                theta = jnp.asarray(np.exp(z))
                n_dev = len(jax.devices()) if n >= len(jax.devices()) else 1
                z_batch = obj.encode(theta)
                compiled, compile_s = batch_module.compiled_batch_costs(obj, z_batch, n_dev)
                call = lambda: compiled(z_batch)  # noqa: E731
                call()
                run_s = min(timed(call)[0] for _ in range(2 if n >= 4096 else 3))
                steps = n * scn.n_steps
                flops = 4 * vf_flops[jnp.dtype(dtype).name] * steps if vf_flops else None
                name = jnp.dtype(dtype).name
                row = dict(horizon_s=horizon, dtype=name, swarm=n, devices=n_dev,
                           vector_field_flops=vf, vector_field_transcendentals=vt,
                           compile_s=compile_s, run_s=run_s, particle_steps_per_s=steps / run_s,
                           flops_per_particle_step=(flops / steps) if flops else None,
                           fraction_of_peak=(flops / run_s / peaks[name]) if flops else None)
                if name == "float64" and n in args.numpy_sizes and horizon == plan[0][0]:
                    # the same batch through the NumPy batch-vectorised RK4 (one core: NumPy's
                    # elementwise loops do not thread), the ratio the throughput target names
                    np_s, _ = timed(lambda: ref.rk4_iste("pidsmcb", _gains("pidsmcb", np.exp(z)),
                                                         _y0(n), horizon, args.dt, save_every, STEP, T_STEP))
                    row.update(numpy_rk4_run_s=np_s, numpy_rk4_particle_steps_per_s=steps / np_s,
                               ratio_vs_numpy_rk4=np_s / run_s)
                    print(f"  NumPy batch RK4 N={n}: {steps / np_s / 1e6:.2f} M particle-steps/s "
                          f"(jaxctrl x{np_s / run_s:.2f})")
                rows.append(row)
                frac = f"{row['fraction_of_peak']:.3%}" if flops else "n/a"
                print(f"throughput {name} T={horizon:g}s N={n:6d}: {steps / run_s / 1e6:7.2f} M "
                      f"particle-steps/s (compile {compile_s:.1f} s, peak fraction {frac})")
    return rows, peaks


def gradient_cost(args, save_every, batches=(1, 64)):
    """Seconds per value-and-gradient over seconds per rollout, for one start and for a
    vmapped batch of starts (the Gradient tuner's multi-start), reverse and forward mode."""
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1, dt=args.dt)
    out = {}
    for law in ("pidsmcb",):
        for params in (PARAMS[law], [f"{g}[{j}]" for g in PARAMS[law] for j in (0, 1)]):
            obj = tune.objective(scn, law, params, save_every=save_every)
            for batch in batches:
                rng = np.random.default_rng(1)
                z = obj.z0 + 0.1 * rng.standard_normal((batch, obj.dim))
                # the batch evaluations the tuners run (`tune.evaluate`, `tune.gradients`)
                calls = dict(rollout=batch_module.compiled_batch_costs(obj, z, 1)[0],
                             reverse=batch_module.compiled_batch_gradients(obj, z, 1, "reverse")[0],
                             forward=batch_module.compiled_batch_gradients(obj, z, 1, "forward")[0])
                n_all = len(jax.devices())
                if batch < n_all:
                    # what `tune.gradients` does by default with fewer starts than devices: the
                    # tangents split over all devices (one rollout cannot use a second core)
                    calls["forward_all"] = batch_module.compiled_batch_gradients(
                        obj, z, n_all, "forward")[0]
                for fn in calls.values():
                    jax.block_until_ready(fn(z))
                # interleaved rounds, the best of each: the machine's speed drifts within
                # seconds, and a drift then touches the rollout and the gradients alike
                best = {name: np.inf for name in calls}
                for _ in range(5):
                    for name, fn in calls.items():
                        best[name] = min(best[name], timed(lambda: fn(z))[0])
                t_f, t_r, t_w = best["rollout"], best["reverse"], best["forward"]
                key = f"{law}_{len(params)}_gains" + ("" if batch == 1 else f"_batch{batch}")
                out[key] = dict(batch=batch, rollout_s=t_f, reverse_grad_s=t_r,
                                forward_grad_s=t_w, reverse_over_rollout=t_r / t_f,
                                forward_over_rollout=t_w / t_f)
                line = (f"gradient {law} {len(params)} gains, batch {batch}: rollout "
                        f"{t_f * 1e3:.1f} ms, reverse x{t_r / t_f:.1f}, forward x{t_w / t_f:.1f}")
                if "forward_all" in best:
                    t_a = best["forward_all"]
                    out[key].update(forward_grad_all_devices_s=t_a, devices=n_all,
                                    forward_all_devices_over_rollout=t_a / t_f)
                    line += f", forward on {n_all} devices x{t_a / t_f:.1f}"
                print(line)
    # pidsmcb's chattering boundary layer makes its ISTE rough at rounding level (forward
    # tangents of 1e255), so a gradient descent there follows rounding; computed-torque PID is
    # smooth, and shows what the gradient tuner does where gradients carry information
    for law, params, key in (("pidsmcb", PARAMS["pidsmcb"], "best_cost_against_wall_time"),
                             ("pid", ["Kp", "Ki", "Kd"], "best_cost_against_wall_time_pid")):
        obj = tune.objective(scn, law, params, save_every=save_every)
        curves = {}
        for name, tuner, iters in (("pso", tune.PSO(n_particles=30), 10),
                                   ("gradient", tune.Gradient(n_starts=4), 75)):
            res = tune.run(tuner, obj, jax.random.key(0), iters, progress=False)
            curves[name] = dict(best_cost=res.best_cost, wall_s=res.wall_s,
                                history_best=res.history["best"].tolist(),
                                history_wall_s=res.history["wall_s"].tolist())
            print(f"{law} {name}: best {res.best_cost:.5g} after {res.n_evals} evals, "
                  f"{res.wall_s:.2f} s")
        out[key] = curves
    return out


def main():
    args = ARGS
    save_every = 10
    results = dict(benchmark="tuning", scenario="two_link_ch3", cost="iste", t1=args.t1, dt=args.dt,
                   machine=machine())
    sections = set(args.sections.split(","))
    if "pso" in sections:
        results["pso"] = {law: pso_comparison(law, args, save_every)[0]
                          for law in args.laws.split(",") if law}
    if "throughput" in sections:
        plan = [(1.0, [int(s) for s in args.sizes.split(",") if s]),
                (args.t1, [int(s) for s in args.sizes_long.split(",") if s])]
        results["throughput"], results["peak_flops_per_s"] = throughput(args, save_every, plan)
    if "gradient" in sections:
        results["gradient"] = gradient_cost(args, save_every)
    out = write_results(results, args.out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
