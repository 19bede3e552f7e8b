"""Where a swarm rollout's time goes, piece by piece (the profile behind the fast paths).

All on `two_link_ch3` with PIDSMCB (the tuning benchmark's problem), one CPU device, float64,
each figure the best of 3 runs of 1000 steps, compile time excluded, measured in one process:

1. elementwise cost per element: XLA's `sin`/`cos` against `jaxctrl.fast_paths.trig` and `tanh`/`exp`;
2. the closed-loop vector field alone, ns per particle-evaluation;
3. one RK4 step: diffrax's `AbstractERK` (stage while-loop) against `UnrolledERK` (the same
   tableau, stages unrolled), on a trivial vector field (pure solver overhead) and on the
   closed loop, at 30 and 4096 particles;
4. the batched objective with its arrays as compile-time constants against the same objective
   passed as an argument;
5. the batched objective compiled with XLA's default options against `jaxctrl.compiler_options`
   (the classic loop emitter in float64, 512-bit vectors), float64 and float32, timed in turns.

    python benchmarks/solver_overhead.py [--out benchmarks/results/solver_overhead.json]
"""

from __future__ import annotations

import argparse
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

import jaxctrl
from jaxctrl import tune
from jaxctrl.fast_paths import trig as _trig
from jaxctrl._solvers import RK4, make_solver
from jaxctrl.closed_loop import vector_field as _closed_loop

from _common import machine, write_results  # benchmarks/ is the script's folder

M = 1000
PARAMS = ["Kp", "Ki", "Kd", "K_w", "phi"]


def best_time(fn, *args, repeats=3):
    jax.block_until_ready(fn(*args))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def elementwise(n=4096):
    rows = {}
    for dtype in (jnp.float64, jnp.float32):
        x = jnp.linspace(0.0, 3.0, n, dtype=dtype)
        ops = {"xla_sin": jnp.sin, "xla_cos": jnp.cos, "jaxctrl_sin": _trig.sin,
               "jaxctrl_sincos": lambda y: sum(_trig.sincos(y)), "tanh": jnp.tanh,
               "exp": lambda y: jnp.exp(-y), "multiply_add": lambda y: y * 1.0000001 + 1e-9}
        for name, op in ops.items():
            f = jax.jit(lambda x, op=op: lax.fori_loop(0, M, lambda i, y: op(y) * 0.5 + x, x))
            rows[f"{jnp.dtype(dtype).name}_{name}_ns"] = best_time(f, x) / (n * M) * 1e9
    return rows


def closed_loop_case(n):
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0)
    obj = tune.objective(scn, "pidsmcb", PARAMS)
    ctrl = obj.controller_for(obj.decode(obj.z0))
    y0 = (scn.plant.initial_state(scn.q0, scn.qd0), ctrl.init(scn))
    ys = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n,) + a.shape), y0)
    vf = jax.vmap(lambda t, y: _closed_loop(t, y, (scn, ctrl)), in_axes=(None, 0))
    return scn, obj, ys, vf


def rk_steps(solver, term, y0):
    def run(y):
        state = solver.init(term, 0.0, 1e-3, y, None)
        step = lambda i, y: solver.step(term, i * 1e-3, (i + 1) * 1e-3, y, None, state,  # noqa: E731
                                        made_jump=False)[0]
        return lax.fori_loop(0, M, step, y)
    return jax.jit(run)


def solver_rows(n):
    scn, obj, ys, vf = closed_loop_case(n)
    out = {}
    evals = jax.jit(lambda y: lax.fori_loop(
        0, M, lambda i, y: jax.tree_util.tree_map(lambda a, b: a + 1e-6 * b, y, vf(i * 1e-3, y)), y))
    out["vector_field_ns_per_particle_eval"] = best_time(evals, ys) / (n * M) * 1e9
    trivial = diffrax.ODETerm(lambda t, y, args: jax.tree_util.tree_map(lambda u: -0.5 * u, y))
    closed = diffrax.ODETerm(lambda t, y, args: vf(t, y))
    for label, term in (("trivial", trivial), ("closed_loop", closed)):
        for name, solver in (("diffrax_erk", RK4()), ("unrolled", make_solver("rk4"))):
            s = best_time(rk_steps(solver, term, ys), ys)
            out[f"{label}_{name}_us_per_step"] = s / M * 1e6
            out[f"{label}_{name}_ns_per_particle_step"] = s / (n * M) * 1e9
        out[f"{label}_erk_over_unrolled"] = (out[f"{label}_diffrax_erk_us_per_step"]
                                            / out[f"{label}_unrolled_us_per_step"])
    rng = np.random.default_rng(0)
    z = jnp.asarray(rng.uniform(np.asarray(obj.search_lo), np.asarray(obj.search_hi), (n, obj.dim)))
    constants = jax.jit(lambda zz: jax.vmap(obj.search_cost)(zz))
    argument = eqx.filter_jit(lambda o, zz: jax.vmap(o.search_cost)(zz))
    out["objective_constants_ns_per_particle_step"] = best_time(constants, z) / (n * scn.n_steps) * 1e9
    out["objective_argument_ns_per_particle_step"] = best_time(argument, obj, z) / (n * scn.n_steps) * 1e9
    out["argument_over_constants"] = (out["objective_argument_ns_per_particle_step"]
                                      / out["objective_constants_ns_per_particle_step"])
    return out


def xla_option_rows(n, repeats=5):
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0)
    out = {}
    for dtype in (jnp.float64, jnp.float32):
        name = jnp.dtype(dtype).name
        obj = tune.objective(scn, "pidsmcb", PARAMS, dtype=dtype)
        rng = np.random.default_rng(0)
        z = jnp.asarray(rng.uniform(np.asarray(obj.search_lo), np.asarray(obj.search_hi),
                                    (n, obj.dim)), dtype)
        f = jax.jit(lambda zz: jax.vmap(obj.search_cost)(zz))
        variants = {"default": None, "jaxctrl": jaxctrl.compiler_options(dtype)}
        compiled = {k: f.lower(z).compile(o) for k, o in variants.items()}
        best = dict.fromkeys(variants, np.inf)
        for c in compiled.values():
            jax.block_until_ready(c(z))
        for _ in range(repeats):  # in turns, so that drifts of the machine hit both alike
            for k, c in compiled.items():
                t0 = time.perf_counter()
                jax.block_until_ready(c(z))
                best[k] = min(best[k], time.perf_counter() - t0)
        for k in variants:
            out[f"{name}_{k}_options_ns_per_particle_step"] = best[k] / (n * scn.n_steps) * 1e9
        out[f"{name}_default_over_jaxctrl_options"] = best["default"] / best["jaxctrl"]
        out[f"{name}_jaxctrl_options"] = {k: str(v) for k, v in (variants["jaxctrl"] or {}).items()}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", default="30,4096")
    p.add_argument("--out", default="benchmarks/results/solver_overhead.json")
    args = p.parse_args()
    results = dict(benchmark="solver_overhead", machine=machine())
    results["elementwise"] = elementwise()
    for k, v in results["elementwise"].items():
        print(f"{k:28s} {v:7.2f} ns per element")
    results["rollout"] = {}
    for n in (int(s) for s in args.sizes.split(",")):
        rows = solver_rows(n)
        rows.update(xla_option_rows(n))
        results["rollout"][str(n)] = rows
        for k, v in rows.items():
            if isinstance(v, float):
                print(f"N={n:5d} {k:45s} {v:10.2f}")
    out = write_results(results, args.out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
