"""The `jaxctrl` command line.

    jaxctrl list plants|scenarios|controllers
    jaxctrl tune [--scenario S --controller C --params a,b --cost iste --tuner pso,ga,...
                  --budget EVALS --seed K --out DIR --checkpoint FILE --resume]  (cli/tune.py)
    jaxctrl reproduce [all|chapterN|TABLE_ID ...] [--quick] --out DIR  (cli/reproduce.py)
    jaxctrl simulate [--scenario NAME] [--controller NAME] [--gains default|thesis|generic]
                     [--gain K=V[,V...] ...]
                     [--t1 T] [--dt DT] [--solver S] [--save-every K] [--out DIR]

`simulate` writes DIR/trajectory.npz, DIR/trajectory.csv, DIR/metrics.json and DIR/trajectory.png
and prints a metrics table. Bad input gets one line naming what is valid and exit code 2.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

EXIT_USAGE = 2


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no traceback
        raise _UsageError(message)


def _enable_compilation_cache():
    import jax

    cache = os.environ.get("JAXCTRL_CACHE_DIR", str(Path.home() / ".cache" / "jaxctrl" / "xla"))
    try:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        # importing jaxctrl already ran small computations, which fixed JAX's cache (to none):
        # reset it so that the directory above takes effect
        from jax.experimental.compilation_cache import compilation_cache

        compilation_cache.reset_cache()
    except Exception:  # an older jax without the persistent cache: run uncached
        pass


def _available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _split_cpu(requested):
    """Split the CPU into one JAX device per core (or `requested` devices) before JAX starts
    its backend, so that `tune` shards its swarm and `compare` runs its rollouts side by side.
    A device count the user set in the environment (JAX_NUM_CPU_DEVICES, or XLA_FLAGS with
    --xla_force_host_platform_device_count) is kept unless --devices is given."""
    import jax

    if requested is not None and requested < 1:
        raise _UsageError(f"--devices must be an integer >= 1, got {requested}")
    from .._backend import preset_cpu_devices, set_cpu_devices

    if requested is None and preset_cpu_devices():
        return
    n = _available_cores() if requested is None else requested
    if not set_cpu_devices(n):  # main() called again in one process (tests, notebooks)
        if requested is not None and requested != len(jax.devices()):
            raise _UsageError(f"--devices {requested}: JAX's backend already runs with "
                              f"{len(jax.devices())} device(s) in this process")


def _parse_gains(items):
    gains = {}
    for item in items or []:
        if "=" not in item:
            raise _UsageError(f"--gain expects NAME=VALUE[,VALUE...], got {item!r}")
        name, _, text = item.partition("=")
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise _UsageError(f"--gain {name}: {text!r} is not a number or a comma list of numbers")
        gains[name.strip()] = values[0] if len(values) == 1 else values
    return gains


def add_gain_set_argument(parser):
    """`--gains default|thesis|generic`: the gain set of the controllers' unset gains."""
    parser.add_argument("--gains", default="default", choices=["default", "thesis", "generic"],
                        metavar="SET", help="gain set: default (gains that track on the thesis "
                        "scenarios), thesis (as printed) or generic")


def add_urdf_argument(parser):
    parser.add_argument("--urdf", default=None, metavar="FILE",
                        help="an arm from its URDF file (or a robot of example-robot-data by "
                             "name: panda, ur5, ...); the scenario is then joint_tracking")


def scenario_for(args, default: str, usage_error):
    """(scenario name, overrides) of --scenario and --urdf: an arm of --urdf goes with the
    joint_tracking scenario (the default then)."""
    name = args.scenario or ("joint_tracking" if args.urdf else default)
    if args.urdf is None:
        return name, {}
    if name != "joint_tracking":
        raise usage_error(f"--urdf goes with --scenario joint_tracking, got --scenario {name}")
    import os

    from .. import plants

    if not os.path.isfile(args.urdf) and args.urdf not in plants.ROBOTS:
        raise usage_error(f"--urdf: no such file {args.urdf!r} (nor a robot name of "
                          f"{sorted(plants.ROBOTS)})")
    arm = (plants.from_urdf(args.urdf) if os.path.isfile(args.urdf)
           else plants.robot(args.urdf))
    return name, {"plant": arm}


def _build_parser():
    from .. import controllers, scenarios
    from .._solvers import solver_names

    from .._version import __version__

    parser = _Parser(prog="jaxctrl", description="Simulate and tune manipulator controllers.")
    parser.add_argument("--version", action="version", version=f"jaxctrl {__version__}")
    parser.add_argument("--devices", type=int, default=None, metavar="N",
                        help="split the CPU into N JAX devices (default: one per core)")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    lst = sub.add_parser("list", help="list plants, scenarios or controllers")
    lst.add_argument("what", choices=["plants", "scenarios", "controllers"])
    sim = sub.add_parser("simulate", help="simulate a controller on a thesis scenario")
    sim.add_argument("--scenario", default=None, choices=scenarios.names(), metavar="NAME",
                     help=f"one of {', '.join(scenarios.names())} (default two_link_ch3; "
                          "joint_tracking with --urdf)")
    add_urdf_argument(sim)
    sim.add_argument("--controller", default="pidsmcb", choices=controllers.names(), metavar="NAME",
                     help=f"one of {', '.join(controllers.names())} (default pidsmcb)")
    sim.add_argument("--gain", action="append", metavar="K=V", help="override a gain, e.g. Kp=500 or Kp=500,300")
    add_gain_set_argument(sim)
    sim.add_argument("--t1", type=float, help="final time [s]")
    sim.add_argument("--dt", type=float, help="step size [s]")
    sim.add_argument("--solver", default="rk4", choices=solver_names(), metavar="S",
                     help=f"one of {', '.join(solver_names())} (default rk4)")
    sim.add_argument("--save-every", type=int, default=1, metavar="K", help="record every K-th step")
    sim.add_argument("--out", default="results/simulate", metavar="DIR", help="output folder")
    cmp_ = sub.add_parser("compare", help="compare controllers with the thesis's measures and tables")
    cmp_.add_argument("--scenario", default=None, choices=scenarios.names(), metavar="NAME",
                      help=f"one of {', '.join(scenarios.names())} (default otdirm_ch4; "
                           "joint_tracking with --urdf)")
    add_urdf_argument(cmp_)
    cmp_.add_argument("--controllers", default="bsmc,nnbsmc,nnaobsmc", metavar="A,B,...",
                      help="comma-separated controller names (default bsmc,nnbsmc,nnaobsmc)")
    cmp_.add_argument("--t1", type=float, default=None,
                      help="final time [s] (thesis: 30; with --urdf: 5)")
    cmp_.add_argument("--dt", type=float, default=None,
                      help="step [s] (thesis: 1e-4; with --urdf: 1e-3)")
    cmp_.add_argument("--substeps", type=int, default=None, metavar="K",
                      help="RK4 steps per sample (default 5: 2e-5 s steps on the 1e-4 s grid)")
    cmp_.add_argument("--out", default="results/compare", metavar="DIR", help="output folder")
    add_gain_set_argument(cmp_)
    from .tune import add_parser as add_tune_parser
    from .tune import add_study_parser

    from .reproduce import add_parser as add_reproduce_parser
    from .schedule import add_parser as add_schedule_parser

    add_tune_parser(sub, _UsageError)
    add_study_parser(sub)
    add_schedule_parser(sub)
    add_reproduce_parser(sub)
    return parser


def _cmd_list(args):
    from .. import controllers, plants, scenarios

    registry = {"plants": plants, "scenarios": scenarios, "controllers": controllers}[args.what]
    for name in registry.names():
        print(name)
    return 0


def _metrics_table(traj):
    import numpy as np

    from .. import metrics

    e, tau, ts = traj.error, traj.tau, traj.ts
    rows = {
        "ISE": metrics.ise(ts, e), "IATE": metrics.iate(ts, e), "ISTE": metrics.iste(ts, e),
        "IST2E": metrics.ist2e(ts, e), "MSE": metrics.mse(ts, e),
        "max|e|": np.max(np.abs(np.asarray(e)), axis=0),
        "TV(tau)": metrics.total_variation(ts, tau), "||tau||2": metrics.input_2norm(ts, tau),
    }
    return {k: [float(v) for v in np.atleast_1d(np.asarray(val))] for k, val in rows.items()}


def _step_table(scenario, traj):
    """python-control's step characteristics per joint when the reference is a step (measured
    from the step time and the output there, towards the step's amplitude); else None."""
    import numpy as np

    from .. import metrics
    from ..references import Step

    reference = scenario.reference
    if not isinstance(reference, Step):
        return None
    ts, q = np.asarray(traj.ts), np.asarray(traj.q)
    after = ts >= reference.t_step
    if after.sum() < 2:
        return None
    y0 = q[after][0]
    info = metrics.step_info(ts[after] - ts[after][0], q[after] - y0,
                             y_final=np.asarray(reference.amplitude) - y0)
    return {k: [float(v) for v in np.atleast_1d(np.asarray(val))] for k, val in info.items()}


def _write_outputs(out: Path, traj, table, info):
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(getattr(traj, k)) for k in ("ts", "q", "qd", "q_ref", "qd_ref", "tau", "tau_d")}
    for key, value in traj.outputs.items():
        arrays[f"output_{key}"] = np.asarray(value)
    np.savez(out / "trajectory.npz", **arrays)
    n = arrays["q"].shape[1]
    with open(out / "trajectory.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        cols = ["t"] + [f"{k}{i + 1}" for k in ("q", "qd", "q_ref", "tau", "tau_d") for i in range(n)]
        writer.writerow(cols)
        stacked = np.column_stack([arrays["ts"]] + [arrays[k] for k in ("q", "qd", "q_ref", "tau", "tau_d")])
        writer.writerows(stacked.tolist())
    with open(out / "metrics.json", "w") as fh:
        json.dump({**info, "metrics": table}, fh, indent=2)
    from ..plotting import plot_trajectory

    plot_trajectory(traj, out / "trajectory.png", title=f"{info['controller']} on {info['scenario']}")


def _cmd_simulate(args):
    import numpy as np

    from .. import controllers, scenarios
    from ..simulate import simulate

    from . import checks as check

    check.at_least("--save-every", args.save_every, 1)
    check.positive("--t1", args.t1)
    check.positive("--dt", args.dt)
    check.output_dir("--out", args.out)
    overrides = {k: getattr(args, k) for k in ("t1", "dt") if getattr(args, k) is not None}
    args.scenario, arm = scenario_for(args, "two_link_ch3", _UsageError)
    scenario = scenarios.make(args.scenario, **overrides, **arm)
    given = _parse_gains(args.gain)
    controller = controllers.make(args.controller, scenario.plant, gains=args.gains, **given)
    gains = {**controllers.defaults(args.controller, scenario.plant, args.gains), **given}

    from tqdm import tqdm

    bar = tqdm(total=100, desc="simulate", unit="%", delay=2.0, leave=False, file=sys.stderr)

    def progress(fraction):
        bar.update(int(round(100 * float(fraction))) - bar.n)

    start = time.perf_counter()
    traj = simulate(scenario, controller, solver=args.solver, save_every=args.save_every,
                    progress=progress if args.solver in ("euler", "heun", "midpoint", "ralston", "rk4") else None)
    traj.q.block_until_ready()
    wall = time.perf_counter() - start
    bar.close()
    table = _metrics_table(traj)
    step = _step_table(scenario, traj)
    status = int(traj.status)
    info = dict(scenario=args.scenario, controller=args.controller, solver=args.solver,
                t1=scenario.t1, dt=scenario.dt, n_steps=scenario.n_steps, status=status,
                wall_s=wall, gains={k: np.broadcast_to(np.asarray(v, dtype=float), (scenario.n_dof,)).tolist()
                                    for k, v in gains.items() if not isinstance(v, str)})
    if step is not None:
        info["step_info"] = step
    out = Path(args.out)
    _write_outputs(out, traj, table, info)

    n = len(table["ISE"])
    print(f"{args.controller} on {args.scenario}: {scenario.n_steps} steps of {scenario.dt:g} s "
          f"with {args.solver} in {wall:.2f} s (compile included), status {'ok' if status == 0 else status}")
    header = f"{'metric':<10}" + "".join(f"{'joint ' + str(i + 1):>14}" for i in range(n))
    print(header)
    for key, values in table.items():
        print(f"{key:<10}" + "".join(f"{v:>14.5g}" for v in values))
    if step is not None:
        print("step response (python-control's step_info; times from the step, % of the step):")
        for key, values in step.items():
            print(f"{key:<18}" + "".join(f"{v:>14.5g}" for v in values))
    print(f"wrote {out}/trajectory.npz, trajectory.csv, metrics.json, trajectory.png")
    return 0 if status == 0 else 1


def _cmd_compare(args):
    from .. import controllers
    from ..thesis import compare

    from .tune import parse_names

    from . import checks as check

    names = parse_names("--controllers", args.controllers, controllers.names(), "controllers",
                        _UsageError)
    args.scenario, arm = scenario_for(args, "otdirm_ch4", _UsageError)
    # the thesis's grid for its scenarios; an arm of --urdf at its scenario's 1e-3 s
    grid = (5.0, 1e-3, 1) if arm else (30.0, 1e-4, 5)
    args.t1, args.dt, args.substeps = (given if given is not None else default for given, default
                                       in zip((args.t1, args.dt, args.substeps), grid))
    check.step_within(args.dt, args.t1)
    check.output_dir("--out", args.out)
    compare.run_comparison(args.scenario, [], t1=args.t1, dt=args.dt, substeps=args.substeps,
                           gains=args.gains, **arm)  # validates before anything compiles
    from tqdm import tqdm

    bar = tqdm(total=100 * len(names), desc="compare", unit="%", delay=2.0, leave=False,
               file=sys.stderr)
    fractions = dict.fromkeys(names, 0.0)

    def progress(name, fraction):  # the rollouts run side by side: the bar shows their sum
        fractions[name] = float(fraction)
        bar.update(int(round(100 * sum(fractions.values()))) - bar.n)

    try:
        result = compare.run_comparison(args.scenario, names, t1=args.t1, dt=args.dt,
                                        substeps=args.substeps, progress=progress,
                                        gains=args.gains, **arm)
    finally:
        bar.close()
    table = compare.write(result, Path(args.out))
    print(table)
    print(f"wrote {args.out}/compare.md, compare.json, compare.csv, torque_boxplot.png")
    return 0


def main(argv=None) -> int:
    """Entry point of the `jaxctrl` console script."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        _enable_compilation_cache()  # before anything compiles: JAX fixes the cache at its first use
        parser = _build_parser()
        args = parser.parse_args(argv)
        if args.devices is not None and args.devices < 1:
            raise _UsageError(f"--devices must be an integer >= 1, got {args.devices}")
        if args.command is None:
            parser.print_help()
            return 0
        distributed = None
        if args.command == "tune":
            from .. import distributed

            distributed.check_arguments(args.coordinator, args.num_processes, args.process_id)
        _split_cpu(args.devices)
        if distributed is not None and args.coordinator is not None:
            distributed.initialize(args.coordinator, args.num_processes, args.process_id)
        if args.command == "list":
            return _cmd_list(args)
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "tune":
            from .tune import cmd_tune

            return cmd_tune(args, _UsageError)
        if args.command == "schedule":
            from .schedule import cmd_schedule

            return cmd_schedule(args, _UsageError)
        if args.command == "reproduce":
            from .reproduce import cmd_reproduce

            return cmd_reproduce(args, _UsageError)
        if args.command == "study":
            from .tune import cmd_study

            return cmd_study(args, _UsageError)
        return _cmd_simulate(args)
    except _UsageError as err:
        print(f"jaxctrl: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as err:
        print(f"jaxctrl: error: {err}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
