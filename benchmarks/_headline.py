"""One headline figure of README's table, measured on whichever jaxctrl is on the path (run by
`old_vs_new.py` once per checkout, in a fresh process each time). Prints one JSON line.

    python benchmarks/_headline.py pso|throughput|compare|gradient

Written against the API both sides share: a rollout that knows it is batched says so where
`simulate` takes `batched=` (the new core), and is traced under `vmap` otherwise (the old one).
"""

from __future__ import annotations

import inspect
import json
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxctrl
from jaxctrl import tune

BATCHED = {"batched": True} if "batched" in inspect.signature(jaxctrl.simulate).parameters else {}


def pso():
    """PSO 30 x 50 on SMCB (2-DOF, 5 s at 1e-3 s, ISTE): first run (compile included), second."""
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=5.0, dt=1e-3)
    obj = tune.objective(scn, "smcb", ["lam", "K_w", "phi"], cost="iste", save_every=10)
    pso_ = tune.PSO(n_particles=30)
    out = {}
    for label in ("cold", "warm"):
        start = time.perf_counter()
        res = tune.run(pso_, obj, jax.random.key(0), 50, progress=False)
        out[f"{label}_s"] = time.perf_counter() - start
        out[f"{label}_compile_s"] = res.compile_s
        out["best_cost"] = float(res.best_cost)
    return out


def _throughput(name, scenario, batch, steps=1000):
    scn0 = jaxctrl.scenarios.make(scenario)
    scn = jaxctrl.scenarios.make(scenario, t1=steps * scn0.dt)
    gains = jaxctrl.controllers.gain_names(name)
    defaults = jaxctrl.controllers.defaults(name, scn.plant)
    rng = np.random.default_rng(0)
    values = [jnp.asarray(np.asarray(defaults[g], float) * np.ones((batch, scn.n_dof))
                          * rng.uniform(0.8, 1.2, (batch, scn.n_dof))) for g in gains]

    def cost(v):
        ctrl = jaxctrl.controllers.make(name, scn.plant, **dict(zip(gains, v)))
        traj = jaxctrl.simulate(scn, ctrl, save_every=10, **BATCHED)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(cost)).lower(values).compile(jaxctrl.compiler_options())
    compile_s = time.perf_counter() - start
    compiled(values).block_until_ready()
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        compiled(values).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return batch * steps / best, compile_s


def throughput():
    """Particle-steps/s of the vmapped 2-DOF + SMCB and OTDIRM + BSMC at 256 and 1024."""
    out = {}
    for batch in (256, 1024):
        for label, (name, scenario) in (("two_link_smcb", ("smcb", "two_link_ch3")),
                                        ("otdirm_bsmc", ("bsmc", "otdirm_ch4"))):
            rate, compile_s = _throughput(name, scenario, batch)
            out[f"{label}_{batch}"] = rate
            out[f"{label}_{batch}_compile_s"] = compile_s
        out[f"ratio_{batch}"] = out[f"otdirm_bsmc_{batch}"] / out[f"two_link_smcb_{batch}"]
    return out


def compare():
    """`jaxctrl compare` of BSMC, NNBSMC, NNAOBSMC on the thesis grid (0..30 s at 1e-4 s)."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import sys; from jaxctrl.cli import main; "
                        "sys.exit(main(sys.argv[1:]))", "compare", "--scenario", "otdirm_ch4",
                        "--controllers", "bsmc,nnbsmc,nnaobsmc", "--t1", "30", "--dt", "1e-4",
                        "--out", tmp], check=True, capture_output=True)
        return {"command_s": time.perf_counter() - start}


def gradient():
    """Compile time of one rollout's reverse-mode ISTE gradient, NNAOIBTSMC on the OTDIRM."""
    name = "nnaoibtsmc"
    scn0 = jaxctrl.scenarios.make("otdirm_ch5")
    scn = jaxctrl.scenarios.make("otdirm_ch5", t1=1000 * scn0.dt)
    gains = jaxctrl.controllers.gain_names(name)
    defaults = jaxctrl.controllers.defaults(name, scn.plant)
    values = [jnp.asarray(np.asarray(defaults[g], float) * np.ones(scn.n_dof)) for g in gains]

    def cost(v):
        ctrl = jaxctrl.controllers.make(name, scn.plant, **dict(zip(gains, v)))
        traj = jaxctrl.simulate(scn, ctrl, save_every=10)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    start = time.perf_counter()
    jax.jit(jax.grad(cost)).lower(values).compile(jaxctrl.compiler_options())
    return {"compile_s": time.perf_counter() - start}


if __name__ == "__main__":
    figure = sys.argv[1]
    result = {"pso": pso, "throughput": throughput, "compare": compare, "gradient": gradient}[figure]()
    print(json.dumps({"figure": figure, "jax": jax.__version__, **result}))
