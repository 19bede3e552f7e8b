"""Any arm from URDF: how each registered law tracks with its default gains, arm by arm.

For each robot of example-robot-data (`jaxctrl.plants.robot`) and each law that takes a model,
one rollout of `joint_tracking` (the 10 % effort step at 1 s, the arm's own step size) with the
default gains (`controllers._sized`: sized to the arm), and its worst joint's tail RMS error
(rad, the last quarter of the horizon), the torque's total variation over 1 ms samples, and
whether the rollout finished. Not a speed benchmark: a table of what a user gets before tuning.

    python benchmarks/any_arm_defaults.py [--robots panda,ur5,...] [--laws smcb,nnaosmc,...]
                                          [--t1 2.0] [--out benchmarks/results/any_arm_defaults.json]
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

import jaxctrl
from jaxctrl import controllers, plants, scenarios

try:
    from benchmarks._common import machine, write_results
except ImportError:  # run as a script from benchmarks/
    from _common import machine, write_results

ROBOTS = ("panda", "ur3", "ur5", "ur10", "kinova", "xarm7", "z1", "so101")
LAWS = ("pd", "pid", "smc", "smcb", "bsmc", "pidsmcb", "ibsmc", "tsmc", "btsmc", "ibtsmc",
        "nnsmc", "nnbsmc", "nnibsmc", "nntsmc", "nnbtsmc", "nnibtsmc",
        "nnaosmc", "nnaobsmc", "nnaoibsmc", "nnaotsmc", "nnaobtsmc", "nnaoibtsmc")


def measure(robot: str, laws, t1: float) -> dict:
    arm = plants.robot(robot)
    scn = scenarios.make("joint_tracking", plant=arm, t1=t1)
    every = max(1, round(1e-3 / scn.dt))
    rows = {}
    for name in laws:
        start = time.perf_counter()
        traj = jaxctrl.simulate(scn, controllers.make(name, arm), save_every=every)
        error, tau = np.asarray(traj.error), np.asarray(traj.tau)
        finite = bool(np.all(np.isfinite(error)))
        tail = np.sqrt((error[int(0.75 * len(error)):] ** 2).mean(axis=0))
        rows[name] = dict(tail_rms=float(tail.max()) if finite else float("inf"),
                          worst_joint=arm.joint_names[int(np.argmax(tail))] if finite else None,
                          total_variation=float(np.abs(np.diff(tau, axis=0)).sum()),
                          status=int(traj.status), seconds=time.perf_counter() - start)
        print(f"{robot:7s} {name:11s} tail {rows[name]['tail_rms']:.3g} rad  "
              f"TV {rows[name]['total_variation']:.4g}  status {rows[name]['status']}",
              flush=True)
    return dict(dt=scn.dt, laws=rows)


def table(results: dict) -> str:
    robots = list(results["robots"])
    lines = ["| law | " + " | ".join(robots) + " |", "|---|" + "---|" * len(robots)]
    for name in results["laws"]:
        cells = [f"{results['robots'][r]['laws'][name]['tail_rms']:.2g}" for r in robots]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", default=",".join(ROBOTS))
    parser.add_argument("--laws", default=",".join(LAWS))
    parser.add_argument("--t1", type=float, default=2.0)
    parser.add_argument("--out", default="benchmarks/results/any_arm_defaults.json")
    args = parser.parse_args()
    robots, laws = args.robots.split(","), args.laws.split(",")
    for robot in robots:
        if robot not in plants.urdf.ROBOTS:
            parser.error(f"--robots: unknown robot {robot!r}; known: {sorted(plants.urdf.ROBOTS)}")
    for name in laws:
        if name not in controllers.names():
            parser.error(f"--laws: unknown law {name!r}")
    results = dict(machine=machine(), t1=args.t1, laws=laws, robots={})
    for robot in robots:
        results["robots"][robot] = measure(robot, laws, args.t1)
        # each rollout is its own program, and XLA keeps ~650 memory maps per compiled arm law:
        # a few hundred would exhaust the kernel's map count (LLVM: "Unable to allocate section
        # memory"); none of them is run again
        jax.clear_caches()
    print(f"\nworst joint's tail RMS error (rad), last quarter of {args.t1} s:\n{table(results)}")
    print(f"written to {write_results(results, args.out)}")


if __name__ == "__main__":
    main()
