"""Which solver for `jaxctrl compare`: RK4 with substeps against adaptive solvers.

On `otdirm_ch4` (the thesis grid samples every 1e-4 s) with one controller (default BSMC),
each solver integrates the same closed loop over 0..t1 and the compare table's measures
(MSE of q_d - q, total variation and 2-norm of the torque, per link) are taken on the 1e-4 s
grid. Reported per solver: the measures, their largest relative departure from RK4 at
10 substeps (the reference), the number of steps and of vector-field evaluations, compile
time and run time of one unbatched rollout. RK4 runs as `jaxctrl compare` runs it; the
adaptive solvers (explicit Tsit5 / Dopri5, implicit Kvaerno3 / Kvaerno5) through
`diffrax.diffeqsolve` with a PID step-size controller (atol = 1e-3 rtol), their step counts
from diffrax's `stats`.

    python benchmarks/compare_solvers.py [--controller bsmc] [--t1 3]
        [--solvers rk4:5,rk4:10,tsit5:1e-6,kvaerno5:1e-6]
        [--out benchmarks/results/compare_solvers.json]
"""

from __future__ import annotations

import argparse
import time

import diffrax
import jax
import numpy as np

import jaxctrl
from jaxctrl import metrics

from _common import machine, write_results  # benchmarks/ is the script's folder

GRID_DT = 1e-4
# vector-field evaluations per step (first-same-as-last counted; an implicit stage's Newton
# iterations counted once: a lower bound for the Kvaerno methods)
STAGES = {"tsit5": 6, "dopri5": 6, "kvaerno3": 4, "kvaerno5": 7}
SOLVERS = {"tsit5": diffrax.Tsit5, "dopri5": diffrax.Dopri5, "kvaerno3": diffrax.Kvaerno3,
           "kvaerno5": diffrax.Kvaerno5}


def _measures(traj):
    return {"mse": np.asarray(metrics.mse(traj.ts, traj.error)).tolist(),
            "tv": np.asarray(metrics.total_variation(traj.ts, traj.tau)).tolist(),
            "norm2": np.asarray(metrics.input_2norm(traj.ts, traj.tau)).tolist()}


def _timed(fn):
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower().compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(compiled())
    return out, compile_s, time.perf_counter() - t0


def fixed_step(controller, t1, substeps):
    scn = jaxctrl.scenarios.make("otdirm_ch4", t1=t1, dt=GRID_DT / substeps)
    ctrl = jaxctrl.controllers.make(controller, scn.plant)
    traj, compile_s, run_s = _timed(lambda: jaxctrl.simulate(scn, ctrl, save_every=substeps))
    steps = scn.n_steps
    return dict(_measures(traj), steps=steps, evaluations=4 * steps, compile_s=compile_s,
                run_s=run_s, status=int(traj.status))


def adaptive(controller, t1, name, rtol):
    """`jaxctrl.simulate` with a diffrax solver object and PID step-size control, saved on
    the grid."""
    scn = jaxctrl.scenarios.make("otdirm_ch4", t1=t1, dt=GRID_DT)
    ctrl = jaxctrl.controllers.make(controller, scn.plant)
    stepsize = diffrax.PIDController(rtol=rtol, atol=rtol * 1e-3)
    traj, compile_s, run_s = _timed(lambda: jaxctrl.simulate(
        scn, ctrl, solver=SOLVERS[name](), stepsize_controller=stepsize, max_steps=10_000_000))
    steps, rejected = int(traj.stats["num_steps"]), int(traj.stats["num_rejected_steps"])
    return dict(_measures(traj), steps=steps, rejected=rejected,
                evaluations=STAGES[name] * (steps + rejected), compile_s=compile_s,
                run_s=run_s, status=int(traj.status))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--controller", default="bsmc")
    p.add_argument("--t1", type=float, default=3.0)
    p.add_argument("--solvers", default="rk4:5,rk4:10,tsit5:1e-6,kvaerno5:1e-6")
    p.add_argument("--out", default="benchmarks/results/compare_solvers.json")
    args = p.parse_args()
    rows = {}
    for spec in args.solvers.split(","):
        name, value = spec.split(":")
        if name == "rk4":
            rows[spec] = fixed_step(args.controller, args.t1, int(value))
        else:
            rows[spec] = adaptive(args.controller, args.t1, name, float(value))
    reference = rows.get("rk4:10")
    for spec, row in rows.items():
        if reference is not None and "tv" in row:
            row["max_rel_departure"] = max(
                float(np.max(np.abs(np.asarray(row[k]) - reference[k]) / np.abs(reference[k])))
                for k in ("mse", "tv", "norm2"))
        dep = row.get("max_rel_departure")
        print(f"{spec:14s} steps {row['steps']:>8d} evals {row['evaluations']:>8d} "
              f"compile {row['compile_s']:5.1f} s run {row['run_s']:6.2f} s "
              f"TV {np.round(row.get('tv', []), 1)} "
              f"departure {'-' if dep is None else f'{dep:.2%}'}", flush=True)
    out = write_results(dict(benchmark="compare_solvers", scenario="otdirm_ch4",
                             controller=args.controller, t1=args.t1, grid_dt=GRID_DT,
                             machine=machine(), solvers=rows), args.out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
