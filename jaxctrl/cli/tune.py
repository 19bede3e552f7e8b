"""`jaxctrl tune`: run tuners side by side on one objective and an equal evaluation budget.

    jaxctrl tune [--scenario S] [--controller C] [--params a,b,c] [--cost iste]
                 [--tuner pso,ga,nelder_mead,gradient] [--budget EVALS] [--seed K]
                 [--t1 T] [--dt DT] [--bounds a=LO:HI,...] [--out DIR]
                 [--max-torque N,.. [--saturate] --max-torque-rate R --constraint max_error=E@T]
                 [--no-resolve-steps] [--step-tolerance REL --torque-tolerance REL]
                 [--cost a,b --weights W] [--uncertainty REL --n-uncertain N
                 --disturbance-levels P,.. --aggregate max|mean|cvar:A] [--repeats K]
                 [--checkpoint FILE] [--checkpoint-every K] [--resume]
                 [--coordinator HOST:PORT --num-processes N --process-id I]

With no arguments: `pidsmcb` on `two_link_ch3` (Kp, Ki, Kd, K_w, phi shared by both joints,
ISTE over 3 s at 1e-3 s, the 10 % step at 1 s), all four tuners, 300 evaluations each, in the
box [x/10, 10x] around the default gains (jaxctrl's tuned ones, `--gains thesis` for the
printed ones, whose box holds no gain that rejects the step). Writes
DIR/result.json (keyed by tuner name; with each best law's tail RMS error per joint over the
last 20 % of the horizon, its peak torque and `tracks`, `tune.tracking`), DIR/config.json, DIR/history.csv and DIR/tuning.png (best cost against
evaluations and against wall-clock time), and prints a table. Every best point is re-run at
dt/2 and dt/10 (`"step_check"` in result.json; a warning when it is not resolved); with a
constraint flag, each constraint's value and whether it holds; `--saturate` clips the torque at
the `--max-torque` limit inside the loop (`jaxctrl.saturation`). Several costs (`--cost
iste,tv`): the front instead (`cli/front.py`); `--uncertainty` / `--disturbance-levels`: also
the held-out check (`cli/robust.py`); `--repeats K`: K seeds per tuner instead
(`cli/repeats.py`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

DEFAULTS = dict(scenario="two_link_ch3", controller="pidsmcb", params="Kp,Ki,Kd,K_w,phi",
                cost="iste", tuner="pso,ga,nelder_mead,gradient", budget=300, t1=3.0)
POPULATION = {"pso": 20, "ga": 20, "nelder_mead": 4, "gradient": 4}


def add_parser(sub, usage_error):
    from .. import controllers, scenarios
    from ..tune import ALL_COSTS, TUNERS

    p = sub.add_parser("tune", help="tune a controller's gains with PSO, GA, Nelder-Mead, gradients")
    p.add_argument("--scenario", default=None, choices=scenarios.names(), metavar="S",
                   help=f"one of {', '.join(scenarios.names())} (default {DEFAULTS['scenario']}; "
                        "joint_tracking with --urdf)")
    from . import add_urdf_argument

    add_urdf_argument(p)
    p.add_argument("--controller", default=DEFAULTS["controller"], choices=controllers.names(),
                   metavar="C", help=f"default {DEFAULTS['controller']}")
    p.add_argument("--params", default=None, metavar="a,b,c",
                   help="gains to tune (Kp: all joints, Kp[0]: one joint; default: pidsmcb's "
                        "Kp,Ki,Kd,K_w,phi, else every gain of the controller)")
    p.add_argument("--cost", default=DEFAULTS["cost"], metavar="J[,J...]",
                   help=f"one of {', '.join(ALL_COSTS)} (default iste); two or more (iste,tv): "
                        "the trade-off front, written to front.json, front.csv, front.png")
    p.add_argument("--weights", type=int, default=16, metavar="W",
                   help="with several costs: the weights of the scalarisation sweep (default 16)")
    p.add_argument("--tuner", default=DEFAULTS["tuner"], metavar="T,...",
                   help=f"comma list of {', '.join(TUNERS)} (default all four)")
    p.add_argument("--budget", type=int, default=DEFAULTS["budget"], metavar="EVALS",
                   help="objective evaluations per tuner (default 300)")
    p.add_argument("--population", type=int, default=None, metavar="P",
                   help="particles / population / starts per iteration (default: pso 20, ga 20, "
                        "nelder_mead 4, gradient 4)")
    p.add_argument("--seed", type=int, default=0, metavar="K")
    p.add_argument("--t1", type=float, default=None, help="final time [s] (default 3)")
    p.add_argument("--dt", type=float, default=None, help="step [s] (default: the scenario's)")
    p.add_argument("--bounds", default=None, metavar="a=LO:HI,...",
                   help="search bounds per parameter (default [x/10, 10x] around the start)")
    p.add_argument("--out", default="results/tune", metavar="DIR")
    from . import add_gain_set_argument

    add_gain_set_argument(p)
    p.add_argument("--checkpoint", default=None, metavar="FILE",
                   help="save tuner state, key and history (one file per tuner: FILE.<tuner>)")
    p.add_argument("--checkpoint-every", type=int, default=5, metavar="K",
                   help="iterations between checkpoints (default 5)")
    p.add_argument("--resume", action="store_true", help="continue from --checkpoint")
    p.add_argument("--max-torque", default=None, metavar="N[,N...]",
                   help="constraint: peak |tau| per joint (N m, one value or one per joint)")
    p.add_argument("--saturate", action="store_true",
                   help="the actuator saturates at --max-torque (the scenario's torque_limit, "
                        "clipped on the continuous loop): tune laws that track through the "
                        "saturated transient instead of laws whose torque never reaches the limit")
    p.add_argument("--max-torque-rate", type=float, default=None, metavar="R",
                   help="constraint: the torque's total variation per second (N m/s)")
    p.add_argument("--constraint", action="append", default=[], metavar="max_error=E[@T]",
                   help="constraint: |q_d - q| <= E (rad) after T s (default 0); repeatable")
    p.add_argument("--step-tolerance", type=float, default=0.1, metavar="REL",
                   help="the step check: largest relative change of the best cost between dt "
                        "and dt/10 (default 0.1)")
    p.add_argument("--torque-tolerance", type=float, default=0.5, metavar="REL",
                   help="the step check: largest relative change of the peak torque (default 0.5)")
    p.add_argument("--resolve-steps", action=argparse.BooleanOptionalAction, default=True,
                   help="re-run every evaluation at dt/2 and treat a point whose cost or peak "
                        "torque moves beyond the tolerances as infeasible, so that the tuners "
                        "keep to optima the integrator resolves (default on; about 3x the work)")
    p.add_argument("--uncertainty", type=float, default=0.0, metavar="REL",
                   help="robust tuning: every plant parameter perturbed by up to +-REL "
                        "(e.g. 0.1), --n-uncertain plants in the same batch as the swarm")
    p.add_argument("--n-uncertain", type=int, default=8, metavar="N",
                   help="robust tuning: sampled plants (default 8)")
    p.add_argument("--disturbance-levels", default=None, metavar="P,P,...",
                   help="robust tuning: step disturbance levels in %% of the maximum torque")
    p.add_argument("--aggregate", default="mean", metavar="max|mean|cvar:A",
                   help="robust tuning: the cost over the batch of plants and levels (default mean)")
    p.add_argument("--repeats", type=int, default=1, metavar="K",
                   help="run K seeds of every tuner as one vmapped batch and report the median "
                        "and IQR of the best cost (repeats.json; Wilcoxon tests between tuners)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--coordinator", default=None, metavar="HOST:PORT",
                   help="run as one of several processes (JAX's multi-controller model): the "
                        "address process 0 serves; with --num-processes and --process-id")
    p.add_argument("--num-processes", type=int, default=None, metavar="N")
    p.add_argument("--process-id", type=int, default=None, metavar="I")
    return p


def parse_names(flag, text, valid, noun, usage_error) -> list[str]:
    """A comma list of names from `valid`, or one usage error naming what is valid."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in names if t not in valid]
    if not names or unknown:
        raise usage_error(f"{flag}: unknown {unknown or 'empty list'}; valid {noun} are "
                          f"{', '.join(valid)}")
    return names


def _parse_bounds(text, usage_error):
    if not text:
        return None
    bounds = {}
    for item in text.split(","):
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            if not (sep and sep2):
                raise ValueError
            bounds[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise usage_error(f"--bounds expects NAME=LO:HI[,NAME=LO:HI...], got {item!r}") from None
    return bounds


def build_objective(args, usage_error):
    from .. import controllers, scenarios, tune

    overrides = {"t1": args.t1 if args.t1 is not None else DEFAULTS["t1"]}
    if args.dt is not None:
        overrides["dt"] = args.dt
    from . import scenario_for

    args.scenario, arm = scenario_for(args, DEFAULTS["scenario"], usage_error)
    scenario = scenarios.make(args.scenario, **overrides, **arm)
    params = args.params
    if params is None:
        params = (DEFAULTS["params"] if args.controller == "pidsmcb"
                  else ",".join(controllers.gain_names(args.controller)))
    from .tune_limits import parse_constraints, parse_robust

    limits = parse_constraints(args, usage_error)
    robust = parse_robust(args, usage_error)
    if args.saturate:
        if "max_torque" not in limits:
            raise usage_error("--saturate needs --max-torque N[,N...] (the actuator's limit)")
        if len(limits["max_torque"]) not in (1, scenario.n_dof):
            raise usage_error(f"--max-torque: expected 1 or {scenario.n_dof} values (one per "
                              f"joint), got {len(limits['max_torque'])}")
        scenario = scenarios.make(args.scenario, **overrides, **arm,
                                  torque_limit=(limits["max_torque"] if len(limits["max_torque"]) > 1
                                                else limits["max_torque"][0]))
    # a torque constraint is checked at every step (peaks between samples count)
    save_every = 1 if limits or scenario.n_steps % 10 else 10
    try:
        return tune.objective(scenario, args.controller, params, cost=args.cost,
                              bounds=_parse_bounds(args.bounds, usage_error), save_every=save_every,
                              controller_options=dict(gains=args.gains), constraints=limits,
                              resolve_steps=args.resolve_steps,
                              step_tolerances=(args.step_tolerance, args.torque_tolerance),
                              **robust)
    except ValueError as err:
        if "step disturbance" in str(err):  # an unreachable limit: a usage error, before the run
            raise usage_error(f"--max-torque: {err}") from None
        raise


def make_tuner(name, population):
    from .. import tune

    size = population or POPULATION[name]
    if name == "pso":
        return tune.PSO(n_particles=size)
    if name == "ga":
        return tune.GA(population=size)
    if name == "nelder_mead":
        return tune.NelderMead(n_starts=size)
    return tune.Gradient(n_starts=size)


def _plot(results, path):
    from ..thesis.figures import convergence

    convergence({name: r.history for name, r in results.items()}, path)


def cmd_tune(args, usage_error) -> int:
    import sys

    import jax

    from .. import tune

    from . import checks as check

    names = parse_names("--tuner", args.tuner, list(tune.TUNERS), "tuners", usage_error)
    costs = parse_names("--cost", args.cost, list(tune.ALL_COSTS), "costs", usage_error)
    if len(set(costs)) != len(costs):
        raise usage_error(f"--cost names a cost twice: {args.cost!r}")
    args.cost = costs[0] if len(costs) == 1 else ",".join(costs)
    check.at_least("--seed", args.seed, 0)
    check.at_least("--budget", args.budget, 1)
    check.output_dir("--out", args.out)
    for flag in ("--step-tolerance", "--torque-tolerance"):
        value = getattr(args, flag[2:].replace("-", "_"))
        if not (math.isfinite(value) and value > 0):
            raise usage_error(f"{flag} must be > 0, got {value}")
    if args.checkpoint:
        check.output_file("--checkpoint", f"{args.checkpoint}.{names[0]}")
    if args.population is not None and args.population < 2:
        raise usage_error(f"--population must be an integer >= 2, got {args.population}")
    if args.checkpoint_every < 1:
        raise usage_error(f"--checkpoint-every must be >= 1, got {args.checkpoint_every}")
    if args.resume and not args.checkpoint:
        raise usage_error("--resume needs --checkpoint FILE")
    if args.resume and not any(Path(f"{args.checkpoint}.{n}").is_file() for n in names):
        raise usage_error(f"--resume: no checkpoint {args.checkpoint}.<tuner> exists for "
                          f"{', '.join(names)} (drop --resume to start afresh)")
    if args.resume:
        from ..tune.checkpoint import read_header

        for n in names:  # a file that is not a jaxctrl checkpoint is refused before compiling
            if Path(f"{args.checkpoint}.{n}").is_file():
                read_header(f"{args.checkpoint}.{n}")
    objective = build_objective(args, usage_error)
    if len(costs) > 1:
        from .front import cmd_front

        population_tuners = [n for n in names if n != "gradient"]
        if not population_tuners:
            raise usage_error("--cost with several costs needs a population tuner "
                              "(--tuner pso, ga or nelder_mead)")
        return cmd_front(args, objective, population_tuners[0],
                         make_tuner(population_tuners[0], args.population), usage_error)
    tuners = {n: make_tuner(n, args.population) for n in names}
    for name, tuner in tuners.items():
        size = tuner.population_size(objective.dim)
        if args.budget < size:
            raise usage_error(f"--budget {args.budget} is below one iteration of {name} "
                              f"({size} evaluations)")
    if args.repeats < 1:
        raise usage_error(f"--repeats must be an integer >= 1, got {args.repeats}")
    if args.repeats > 1:
        from .repeats import cmd_repeats

        return cmd_repeats(args, objective, tuners)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, tuner in tuners.items():
        n_iters = args.budget // tuner.population_size(objective.dim)
        checkpoint = f"{args.checkpoint}.{name}" if args.checkpoint else None
        # progress between chunks (no host callback inside): the compiled loop then goes to
        # the persistent compilation cache and a repeated command does not recompile it
        results[name] = tune.run(tuner, objective, jax.random.key(args.seed), n_iters,
                                 checkpoint=checkpoint,
                                 checkpoint_every=args.checkpoint_every if checkpoint else None,
                                 resume=args.resume and Path(checkpoint).is_file(),
                                 progress=not args.no_progress,
                                 progress_every=None if args.no_progress else -(-n_iters // 10),
                                 step_check=False)
    from ..tune.step_check import advice, step_check
    from ..tune.tracking import tracking

    checked = {name: tracking(objective, r.best_theta) for name, r in results.items()}
    for name, r in results.items():
        r.step_check = step_check(objective, r.best_theta, cost_tolerance=args.step_tolerance,
                                  torque_tolerance=args.torque_tolerance)
        warning = advice(name, r.step_check)
        if warning:
            print(warning, file=sys.stderr)
    payload = {name: {**r.as_dict(), **checked[name]} for name, r in results.items()}
    (out / "result.json").write_text(json.dumps(payload, indent=1))
    from . import tune_limits

    config = dict(scenario=args.scenario, urdf=args.urdf, controller=args.controller, gains=args.gains,
                  params=list(objective.params),
                  cost=args.cost, budget=args.budget, seed=args.seed,
                  constraints=tune_limits.parse_constraints(args, usage_error),
                  saturate=args.saturate, resolve_steps=args.resolve_steps,
                  robust=tune_limits.parse_robust(args, usage_error),
                  t1=float(objective.scenarios.t1), dt=float(objective.scenarios.dt),
                  bounds={p: [float(a), float(b)] for p, a, b in
                          zip(objective.params, objective.lo, objective.hi)})
    (out / "config.json").write_text(json.dumps(config, indent=1))
    if args.uncertainty or args.disturbance_levels is not None:
        from .robust import held_out_args, write_robustness

        write_robustness(args, build_objective(held_out_args(args), usage_error), results, out)
    from ..tabular import history_records, write_csv

    write_csv([dict(tuner=name, **row) for name, r in results.items() for row in history_records(r)],
              out / "history.csv")
    _plot(results, out / "tuning.png")
    print(table(results, objective.params, checked))
    robust = (", robustness.json, robustness.png"
              if args.uncertainty or args.disturbance_levels is not None else "")
    print(f"wrote {out}/result.json, config.json, history.csv, tuning.png{robust}")
    return 0


def table(results, params, checked) -> str:
    head = ["tuner", "best cost", "tail RMS", "peak tau", "resolved", "evals", "run s",
            "compile s", "diverged", "infeasible", *params]
    rows = [head, ["---"] * len(head)]
    for name, r in results.items():
        resolved = "-" if r.step_check is None else ("yes" if r.step_check["resolved"] else "NO")
        rows.append([name, f"{r.best_cost:.5g}", f"{max(checked[name]['tail_rms']):.3g}",
                     f"{max(checked[name]['peak_torque']):.4g}", resolved,
                     str(r.n_evals), f"{r.wall_s:.2f}", f"{r.compile_s:.2f}", str(r.n_diverged),
                     str(r.n_infeasible),
                     *[f"{r.best_params[p]:.5g}" if math.isfinite(r.best_params[p]) else "nan"
                       for p in params]])
    return "\n".join("| " + " | ".join(row) + " |" for row in rows)


def add_study_parser(sub):
    from ..thesis.study import TABLES

    p = sub.add_parser("study", help="re-run the thesis's tuning tables and judge its claims on them")
    p.add_argument("--tables", default=",".join(TABLES), metavar="A,B",
                   help=f"comma list of {', '.join(TABLES)} (default all)")
    p.add_argument("--budget", type=int, default=150, metavar="EVALS",
                   help="evaluations per tuning (default 150)")
    p.add_argument("--t1", type=float, default=2.0, help="horizon [s] (default 2; step at 1 s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="results/study", metavar="DIR")
    return p


def cmd_study(args, usage_error) -> int:
    import sys

    from ..thesis import study

    from . import checks as check

    tables = parse_names("--tables", args.tables, list(study.TABLES), "tables", usage_error)
    check.positive("--t1", args.t1, allow_none=False)
    check.at_least("--seed", args.seed, 0)
    check.output_dir("--out", args.out)
    if args.budget < 15:
        raise usage_error(f"--budget must be >= 15 (one population), got {args.budget}")

    def progress(table, elapsed):
        print(f"  {table} done ({elapsed:.0f} s)", file=sys.stderr)

    results = study.run_study(args.budget, args.t1, tables, args.seed, progress=progress)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(results, indent=1, default=float))
    from ..thesis.claims import study_verdicts

    text = study.format_tables(results, study_verdicts(results))
    (out / "study.md").write_text(text + "\n")
    from ..tabular import study_records, write_csv

    write_csv(study_records(results), out / "study.csv")
    print(text)
    print(f"wrote {out}/study.json, study.md, study.csv")
    return 0
