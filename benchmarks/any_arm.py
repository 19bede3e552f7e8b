"""Any arm from URDF: SMCB on the Panda in jaxctrl against MuJoCo, MJX and Pinocchio, one run.

For each batch size N it measures jaxctrl's particle-steps/s of SMCB (generic gains) on the
Panda of example-robot-data (9 joints with the fingers) on `joint_tracking` (RK4 at 1 ms, ISTE
saved every 10 steps), compile apart, on one JAX device and split over one device per core (as
the CLI splits the CPU and `tune` a population), beside:
- the same batch on one device without the `computed_once` fast path (its terms copied into
  every loop that reads them, the code before benchmarks/README.md run 30);
- the thesis's 2-DOF arm with SMCB (`two_link_ch3`), the same steps;
- MuJoCo's C simulator (`mj_step`, RK4, 1 ms, contacts and the joint-limit constraints off: the
  plant's rigid-body dynamics, nothing more) from a Python loop, per core, times the core count
  (what a process per core reaches), and in MuJoCo's own threaded rollout (`mujoco.rollout`,
  one thread per core, no Python between steps); `--mujoco-limits` keeps the limits'
  constraint solver on;
- Pinocchio's C++ `aba` from a Python loop, four calls per RK4 step, per core times the cores;
- MJX on the CPU (`--mjx-sizes 1,64`: its batched step is slow on the CPU), a vmapped
  `lax.scan` of `mjx.step`, against jaxctrl at the same N.
The anchors are re-measured beside every row (this machine's speed drifts within minutes); the
ratios divide by the fastest anchor rate of the run, the least favourable to jaxctrl: the
all-devices rate by the anchor times the cores, the one-device rate by the anchor on one core
(one device keeps more than one core busy: each row records how many). It also
reports the throughput of sub-chains of the Panda (2 to 7 joints) at one N, and the
time to build a reverse-mode gradient of ISTE on the Panda (`tune.gradients`, the evaluation of
the Gradient tuner, on the tree's 6x6 arrays), tracing apart from XLA's compile, beside the same
gradient on the scalar algebra, and one unbatched rollout in either form.

    python benchmarks/any_arm.py [--sizes 1,256,1024,4096] [--t1 0.05] [--mjx-sizes 1,64]
                                 [--mujoco-limits]
                                 [--out benchmarks/results/any_arm.json]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

import jaxctrl
from jaxctrl._backend import preset_cpu_devices, set_cpu_devices
from jaxctrl.tune import batch as tune_batch

try:
    from benchmarks._common import machine, write_results
except ImportError:  # run as a script from benchmarks/
    from _common import machine, write_results

DT = 1e-3


def _timed(fn, repeats=3):
    """(best wall time, CPU time over wall time) of `fn` over `repeats` calls after a warm-up;
    the second is how many cores it keeps busy."""
    fn()  # warm-up
    best = float("inf")
    usage, begin = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    wall, after = time.perf_counter() - begin, resource.getrusage(resource.RUSAGE_SELF)
    return best, (after.ru_utime - usage.ru_utime + after.ru_stime - usage.ru_stime) / wall


def _best(fn, repeats=3):
    return _timed(fn, repeats)[0]


def jaxctrl_rate(scenario, arm, n, gains="generic", devices=1, fast_paths="auto"):
    """(compile s, particle-steps/s, cores busy) of a vmapped batch of n SMCB rollouts over
    K_w, on one device or split over the first `devices` (`jax.shard_map` on `tune`'s mesh,
    each device its own rows, as `tune` splits a population). Cores busy: the run's CPU time
    over its wall time; one device already runs independent loops side by side."""
    def cost(K_w):
        ctrl = jaxctrl.controllers.make("smcb", arm, gains=gains, K_w=K_w)
        traj = jaxctrl.simulate(scenario, ctrl, save_every=10, batched=True,
                                fast_paths=fast_paths)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    K_w = jnp.linspace(40.0, 60.0, n)
    batch = jax.vmap(cost)
    if devices > 1:
        mesh, rows = tune_batch._mesh(devices), PartitionSpec("population")
        batch = jax.shard_map(batch, mesh=mesh, in_specs=rows, out_specs=rows,
                              check_vma=False)  # as tune.batch._evaluate
        K_w = jax.device_put(K_w, NamedSharding(mesh, rows))
    start = time.perf_counter()
    compiled = jax.jit(batch).lower(K_w).compile(jaxctrl.compiler_options())
    compile_s = time.perf_counter() - start
    run, cores_busy = _timed(lambda: compiled(K_w).block_until_ready())
    return compile_s, n * scenario.n_steps / run, cores_busy


def one_rollout_rate(scenario, arm, scalar):
    """(compile s, steps/s) of one SMCB rollout, unbatched: on the 6x6 arrays (what
    `simulate` runs) or, `scalar`, on the scalar algebra (the rollout told it is batched)."""
    def cost(K_w):
        ctrl = jaxctrl.controllers.make("smcb", arm, gains="generic", K_w=K_w)
        traj = jaxctrl.simulate(scenario, ctrl, save_every=10, batched=scalar)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    K_w = jnp.asarray(50.0)
    start = time.perf_counter()
    compiled = jax.jit(cost).lower(K_w).compile(jaxctrl.compiler_options())
    compile_s = time.perf_counter() - start
    return compile_s, scenario.n_steps / _best(lambda: compiled(K_w).block_until_ready())


def gradient_compile(scenario, rows=1, scalar=False):
    """(trace and lower s, compile s, run s) of the reverse-mode ISTE gradient of SMCB's
    (lam, K_w, phi) on `scenario` for `rows` gain vectors, as the Gradient tuner evaluates
    it (on the 6x6 arrays), or, `scalar`, as a vmap of the batched objective's gradient on
    the scalar algebra (the tuner's evaluation before benchmarks/README.md run 25)."""
    from jaxctrl.tune import _space, batch

    obj = jaxctrl.tune.objective(scenario, "smcb", "lam,K_w,phi", save_every=10)
    z = obj.encode(jnp.asarray(_space.starting_values(obj.parameters, obj.controller))[None])
    z = z * jnp.linspace(0.95, 1.05, rows)[:, None]
    if scalar:
        evaluate = jax.vmap(jax.value_and_grad(batch.as_batched(obj).search_cost))
    else:
        evaluate = lambda zz: batch._evaluate(obj, zz, 1, "reverse")  # noqa: E731
    start = time.perf_counter()
    lowered = jax.jit(evaluate).lower(z)
    traced = time.perf_counter()
    compiled = batch._compile(lowered, obj)
    compiled_at = time.perf_counter()
    run = _best(lambda: jax.block_until_ready(compiled(z)), repeats=2)
    return traced - start, compiled_at - traced, run


def _stripped_urdf(path):
    """The URDF without meshes (MuJoCo's importer would look for them)."""
    text = open(path).read()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    return re.sub(r"<collision>.*?</collision>", "", text, flags=re.S)


def mujoco_model(path, limits=False):
    """The URDF in MuJoCo, RK4 at DT, contacts off; `limits=False` also turns the constraint
    solver off (the Panda starts outside joint 4's limit, and jaxctrl's plant has no limits)."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(_stripped_urdf(path))
    model.opt.timestep = DT
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if not limits:
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return model


def mujoco_rate(model, steps=2000):
    """mj_step from a Python loop: steps/s on one core."""
    import mujoco

    data = mujoco.MjData(model)
    data.ctrl[:] = 0.0

    def loop():
        for _ in range(steps):
            mujoco.mj_step(model, data)
    return steps / _best(loop)


def mujoco_threads_rate(model, threads, batch=256, steps=50):
    """MuJoCo's own threaded rollout (`mujoco.rollout`, one thread per core, no Python in
    the loop): total steps/s of `batch` rollouts of `steps` steps on `threads` threads."""
    import mujoco
    from mujoco import rollout

    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    initial = np.tile(state, (batch, 1))
    control = np.zeros((batch, steps, model.nu))
    datas = [mujoco.MjData(model) for _ in range(threads)]  # one per thread
    run = lambda: rollout.rollout(model, datas, initial, control,  # noqa: E731
                                  persistent_pool=True)
    return batch * steps / _best(run)


def pinocchio_rate(path, steps=2000):
    """Pinocchio's aba from a Python loop, four per RK4 step: steps/s on one core."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    q, v, tau = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)

    def loop():
        for _ in range(4 * steps):
            pin.aba(model, data, q, v, tau)
    return steps / _best(loop)


def mjx_rate(model, n, steps=10):
    """(compile s, particle-steps/s) of a vmapped scan of mjx.step."""
    from mujoco import mjx

    mx = mjx.put_model(model)

    def rollout(qpos):
        data = mjx.make_data(mx).replace(qpos=qpos)
        data, _ = jax.lax.scan(lambda d, _: (mjx.step(mx, d), None), data, None, length=steps)
        return data.qpos

    qpos = jnp.zeros((n, model.nq)) + 0.1
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(rollout)).lower(qpos).compile()
    compile_s = time.perf_counter() - start
    return compile_s, n * steps / _best(lambda: compiled(qpos).block_until_ready())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="1,256,1024,4096")
    parser.add_argument("--t1", type=float, default=0.05)
    parser.add_argument("--chain-size", type=int, default=256)
    parser.add_argument("--mjx-sizes", default="", help="batch sizes for MJX, e.g. 1,64 (empty or 'none', the default: skipped)")
    parser.add_argument("--mujoco-limits", action="store_true",
                        help="keep MuJoCo's joint-limit constraints on")
    parser.add_argument("--out", default="benchmarks/results/any_arm.json")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    mjx_sizes = [int(s) for s in args.mjx_sizes.split(",") if s and s != "none"]
    cores = os.cpu_count() or 1
    # one JAX device per core, as the CLI splits the CPU (jaxctrl.cli), unless the
    # environment chose a count
    if not preset_cpu_devices() and not set_cpu_devices(cores):
        print("JAX's backend had already started: the device count stays", len(jax.devices()))
    devices = len(jax.devices())
    path = jaxctrl.plants.urdf.robot_path("panda")
    panda = jaxctrl.plants.from_urdf(path)
    scn = jaxctrl.scenarios.make("joint_tracking", plant=panda, t1=args.t1, torque_limit=False)
    two = jaxctrl.scenarios.make("two_link_ch3", t1=args.t1)
    results = dict(machine=machine(), t1=args.t1, dt=DT, cores=cores, devices=devices, sizes={})

    model = mujoco_model(path, limits=args.mujoco_limits)
    results["mujoco_limits"] = args.mujoco_limits
    anchors = {"mujoco": [], "mujoco_threads": [], "pinocchio": []}

    def measure_anchors():
        anchors["mujoco"].append(mujoco_rate(model))
        anchors["mujoco_threads"].append(mujoco_threads_rate(model, cores))
        anchors["pinocchio"].append(pinocchio_rate(path))
        print(f"MuJoCo C mj_step: {anchors['mujoco'][-1] / 1e3:.1f} k steps/s per core, "
              f"{anchors['mujoco_threads'][-1] / 1e3:.1f} k on {cores} threads (rollout); "
              f"Pinocchio aba x4: {anchors['pinocchio'][-1] / 1e3:.1f} k", flush=True)

    measure_anchors()
    for n in sizes:
        row = {}
        row["compile_s"], row["panda"], row["cores_busy"] = jaxctrl_rate(scn, panda, n)
        if devices > 1 and n % devices == 0:
            (row["all_devices_compile_s"], row["panda_all_devices"],
             row["all_devices_cores_busy"]) = jaxctrl_rate(scn, panda, n, devices=devices)
        # the same batch with the terms copied into their readers (the code before run 30)
        copied = jaxctrl.fast_paths.FastPaths(computed_once=False)
        row["without_computed_once"] = jaxctrl_rate(scn, panda, n, fast_paths=copied)[1]
        row["two_link_compile_s"], row["two_link"], _ = jaxctrl_rate(two, two.plant, n, "default")
        results["sizes"][n] = row
        measure_anchors()
        print(f"N={n}: " + ", ".join(f"{k} {v:.3g}" for k, v in row.items()), flush=True)
    # every row against the fastest anchor rate measured in the run
    results["mujoco_steps_per_s_per_core"] = max(anchors["mujoco"])
    results["mujoco_threads_steps_per_s"] = max(anchors["mujoco_threads"])
    results["pinocchio_rk4_steps_per_s_per_core"] = max(anchors["pinocchio"])
    results["anchor_rates"] = anchors
    for n, row in results["sizes"].items():
        # one device against one core, and every device against every core
        mujoco, pinocchio = (results["mujoco_steps_per_s_per_core"],
                             results["pinocchio_rk4_steps_per_s_per_core"])
        row["vs_mujoco_per_core"] = row["panda"] / mujoco
        row["vs_pinocchio_per_core"] = row["panda"] / pinocchio
        line = (f"N={n}: one device ({row['cores_busy']:.2f} cores busy) "
                f"{row['vs_mujoco_per_core']:.2f} x MuJoCo C, "
                f"{row['vs_pinocchio_per_core']:.2f} x Pinocchio on one core, "
                f"{row['panda'] / row['without_computed_once']:.2f} x without computed_once")
        if "panda_all_devices" in row:
            row["vs_mujoco_all_cores"] = row["panda_all_devices"] / (mujoco * cores)
            row["vs_mujoco_threads"] = row["panda_all_devices"] / results["mujoco_threads_steps_per_s"]
            row["vs_pinocchio_all_cores"] = row["panda_all_devices"] / (pinocchio * cores)
            line += (f"; {devices} devices {row['vs_mujoco_all_cores']:.2f} x MuJoCo C "
                     f"({row['vs_mujoco_threads']:.2f} x its {cores}-thread rollout), "
                     f"{row['vs_pinocchio_all_cores']:.2f} x Pinocchio (on {cores} cores)")
        print(line)
    results["mjx"] = {}
    for n in mjx_sizes:
        compile_s, rate = mjx_rate(model, n)
        mine = results["sizes"][n]["panda"] if n in results["sizes"] else jaxctrl_rate(scn, panda, n)[1]
        results["mjx"][n] = dict(compile_s=compile_s, rate=rate, jaxctrl=mine, vs_mjx=mine / rate)
        print(f"MJX N={n}: compile {compile_s:.1f} s, {rate:.3g} particle-steps/s; jaxctrl "
              f"{mine / rate:.3g} x", flush=True)
    chains = {}
    for link in range(2, 8):
        arm = jaxctrl.plants.from_urdf(path, tip=f"panda_link{link}")
        sub = jaxctrl.scenarios.make("joint_tracking", plant=arm, t1=args.t1, torque_limit=False)
        compile_s, rate, _ = jaxctrl_rate(sub, arm, args.chain_size)
        chains[arm.n_dof] = dict(compile_s=compile_s, rate=rate)
        print(f"{arm.n_dof} joints: compile {compile_s:.1f} s, {rate / 1e3:.1f} k particle-steps/s "
              f"at N = {args.chain_size}", flush=True)
    results["chains"] = chains
    one = {}
    for form, scalar in (("arrays", False), ("scalar", True)):
        compile_s, rate = one_rollout_rate(scn, panda, scalar)
        one[form] = dict(compile_s=compile_s, rate=rate)
        print(f"one rollout ({form}): compile {compile_s:.1f} s, {rate / 1e3:.1f} k steps/s",
              flush=True)
    results["one_rollout"] = one
    with_step = jaxctrl.scenarios.make("joint_tracking", plant=panda, t1=args.t1)
    gradients = {}
    for label, rows, scalar in (("arrays", 1, False), ("arrays_4_rows", 4, False),
                                ("scalar", 1, True), ("scalar_4_rows", 4, True)):
        trace_s, compile_s, run_s = gradient_compile(with_step, rows, scalar)
        gradients[label] = dict(rows=rows, trace_s=trace_s, compile_s=compile_s, run_s=run_s)
        print(f"reverse-mode ISTE gradient on the Panda ({label}): trace {trace_s:.1f} s, "
              f"compile {compile_s:.1f} s, run {run_s:.3f} s ({args.t1} s horizon)", flush=True)
    results["reverse_gradient"] = gradients["arrays"]
    results["reverse_gradients"] = gradients
    print(f"wrote {write_results(results, args.out)}")


if __name__ == "__main__":
    main()
