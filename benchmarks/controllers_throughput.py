"""Per-controller throughput on the controller's thesis scenario, against the 2-DOF SMCB.

For every registered controller: a vmapped batch of rollouts (default 256 and 1024) with gains
spread +-20 % around the defaults, RK4 at the scenario's dt for the same number of steps for
every controller (`--steps`, default 1000), ISTE per rollout, written as a user would
(`jax.jit(jax.vmap(cost))` of `simulate(..., batched=True)`, compiled with `jaxctrl.compiler_options()`). Reported per controller and
batch size: particle-steps/s and its ratio to the 2-DOF arm under SMCB (`two_link_ch3`) in
the same run, compile time apart from run time (best of `--repeats`), and one unbatched
rollout's time per step (what `jaxctrl compare` runs); with `--gradient on`, the time to
compile one rollout's reverse-mode ISTE gradient. `--fast-paths off` measures the plain path.
Writes JSON.

    python benchmarks/controllers_throughput.py [--batches 256,1024] [--steps 1000]
        [--only smcb,bsmc] [--fast-paths auto|off] [--gradient on] [--host-devices K]
        [--out benchmarks/results/controllers_throughput.json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _args():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batches", default="256,1024")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", default="")
    parser.add_argument("--fast-paths", default="auto", choices=["auto", "off"])
    parser.add_argument("--host-devices", type=int, default=1)
    parser.add_argument("--single", default="on", choices=["on", "off"],
                        help="also time one unbatched rollout per controller")
    parser.add_argument("--gradient", default="off", choices=["on", "off"],
                        help="also time the compilation of one rollout's reverse-mode ISTE gradient")
    parser.add_argument("--out", default="benchmarks/results/controllers_throughput.json")
    return parser.parse_args()


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.host_devices > 1:
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "")
                               + f" --xla_force_host_platform_device_count={ARGS.host_devices}")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxctrl  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import machine, write_results  # noqa: E402

BASELINE = ("smcb", "two_link_ch3")


def _case(name, steps):
    scenario = jaxctrl.controllers.thesis_scenario(name)
    dt = jaxctrl.scenarios.make(scenario).dt
    return jaxctrl.scenarios.make(scenario, t1=steps * dt)


def _gain_batch(name, scn, batch, rng):
    gain_names = jaxctrl.controllers.gain_names(name)
    defaults = jaxctrl.controllers.defaults(name, scn.plant)
    values = []
    for g in gain_names:
        base = np.asarray(defaults[g], dtype=float) * np.ones(scn.n_dof)
        if g.startswith("omega"):  # keep 1 < omega1 / omega2 < 2: do not perturb the exponents
            values.append(jnp.full((batch, scn.n_dof), float(np.mean(base))))
        else:
            values.append(jnp.asarray(base * rng.uniform(0.8, 1.2, (batch, scn.n_dof))))
    return gain_names, values


def _cost_fn(name, scn, gain_names, fast_paths, batched=False):
    def cost(values):
        ctrl = jaxctrl.controllers.make(name, scn.plant, **dict(zip(gain_names, values)))
        traj = jaxctrl.simulate(scn, ctrl, save_every=10, fast_paths=fast_paths, batched=batched)
        return jnp.where(traj.ok, jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error)), jnp.inf)
    return cost


def _best_time(fn, arg, repeats):
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(arg))
        best = min(best, time.perf_counter() - start)
    return best


def measure(name, batch, args, fast_paths):
    scn = _case(name, args.steps)
    gain_names, values = _gain_batch(name, scn, batch, np.random.default_rng(0))
    cost = _cost_fn(name, scn, gain_names, fast_paths, batched=True)
    options = jaxctrl.compiler_options(fast_paths=fast_paths)
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(cost)).lower(values).compile(options)
    compile_s = time.perf_counter() - start
    run_s = _best_time(compiled, values, args.repeats)
    costs = np.asarray(compiled(values))
    return dict(scenario=scn.name, plant=type(scn.plant).__name__,
                n_steps=scn.n_steps, batch=batch, compile_s=compile_s, run_s=run_s,
                particle_steps_per_s=batch * scn.n_steps / run_s,
                n_diverged=int(np.sum(~np.isfinite(costs))))


def measure_single(name, args, fast_paths):
    """One rollout, unbatched (what `jaxctrl compare` runs for each controller)."""
    scn = _case(name, args.steps)
    gain_names, values = _gain_batch(name, scn, 1, np.random.default_rng(0))
    one = [v[0] for v in values]
    cost = jax.jit(_cost_fn(name, scn, gain_names, fast_paths))
    compiled = cost.lower(one).compile(jaxctrl.compiler_options(fast_paths=fast_paths))
    run_s = _best_time(compiled, one, args.repeats)
    return dict(single_rollout_s=run_s, single_us_per_step=run_s / scn.n_steps * 1e6)


def measure_gradient(name, args, fast_paths):
    """Lowering + compiling jax.grad of one rollout's ISTE (what a reverse-mode tuner compiles)."""
    scn = _case(name, args.steps)
    gain_names, values = _gain_batch(name, scn, 1, np.random.default_rng(0))
    one = [v[0] for v in values]
    grad = jax.jit(jax.grad(_cost_fn(name, scn, gain_names, fast_paths)))
    start = time.perf_counter()
    compiled = grad.lower(one).compile(jaxctrl.compiler_options(fast_paths=fast_paths))
    compile_s = time.perf_counter() - start
    finite = all(np.all(np.isfinite(np.asarray(g))) for g in compiled(one))
    return dict(grad_compile_s=compile_s, grad_run_s=_best_time(compiled, one, 1),
                grad_finite=bool(finite))


def main():
    args = ARGS
    fast_paths = False if args.fast_paths == "off" else "auto"
    names = [n for n in (args.only.split(",") if args.only else jaxctrl.controllers.names())
             if n and n != "zero"]
    batches = [int(b) for b in args.batches.split(",") if b]
    results = dict(benchmark="controllers_throughput", steps=args.steps, batches=batches,
                   fast_paths=args.fast_paths, baseline=dict(zip(("controller", "scenario"), BASELINE)),
                   machine=machine(), controllers={})
    baseline = {b: measure(BASELINE[0], b, args, fast_paths) for b in batches}
    results["baseline_rows"] = {str(b): row for b, row in baseline.items()}
    print(f"baseline {BASELINE[0]} on {BASELINE[1]}: " + ", ".join(
        f"N={b} {row['particle_steps_per_s'] / 1e6:.3f} M p-s/s" for b, row in baseline.items()))
    for name in names:
        rows = {}
        for b in batches:
            row = measure(name, b, args, fast_paths)
            row["ratio_to_baseline"] = row["particle_steps_per_s"] / baseline[b]["particle_steps_per_s"]
            rows[str(b)] = row
        entry = dict(scenario=rows[str(batches[0])]["scenario"], batches=rows)
        if args.single == "on":
            entry.update(measure_single(name, args, fast_paths))
        if args.gradient == "on":
            entry.update(measure_gradient(name, args, fast_paths))
        results["controllers"][name] = entry
        cells = "  ".join(f"N={b}: {rows[str(b)]['particle_steps_per_s'] / 1e6:6.3f} M p-s/s "
                          f"(x{rows[str(b)]['ratio_to_baseline']:.2f}, compile "
                          f"{rows[str(b)]['compile_s']:.1f} s)" for b in batches)
        single = (f"  single {entry['single_us_per_step']:.1f} us/step"
                  if "single_us_per_step" in entry else "")
        grad = (f"  grad compile {entry['grad_compile_s']:.1f} s" if "grad_compile_s" in entry else "")
        print(f"{name:11s} {entry['scenario']:15s} {cells}{single}{grad}", flush=True)
    out = write_results(results, args.out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
