"""`jaxctrl schedule`: the learned gain-scheduling experiment of §2.6 / §3.3-3.5 end to end.

    jaxctrl schedule [--scenario S] [--controller C] [--params K_w,phi] [--levels 0:11:0.1]
                     [--test-levels 1.75,...] [--models anfis,mlp] [--mf gauss2mf|all]
                     [--budget N] [--seed K] [--t1 T --dt DT] [--out DIR] [--resume]

Defaults reproduce Ch 3 on the 2-DOF arm (PIDSMCB, Table 3.4.5's PID gains fixed, K_w and phi
tuned by PSO at 110 levels over 0..11 % and the 5 test levels of Table 3.4.6). A scenario and
controller of another thesis data set (`schedule.THESIS_DATASETS`: `single_link_ch2` + `bsmc`,
`three_link_ch3` + `pidsmcb`) take that data set's levels, parameters and options. Writes
dataset.json/.csv, training.json, comparison.json/.md, anova.json/.png and models/*.eqx.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

DEFAULT_PRESET = "chapter3"


def add_parser(sub):
    from .. import controllers, scenarios
    from ..networks import MEMBERSHIP_FUNCTIONS

    p = sub.add_parser("schedule", help="PSO data set over disturbance levels, ANFIS/MLP scheduling, "
                                        "comparison and ANOVA (Ch 2-3)")
    p.add_argument("--scenario", default="two_link_ch3", choices=scenarios.names(), metavar="S",
                   help=f"one of {', '.join(scenarios.names())} (default two_link_ch3)")
    p.add_argument("--controller", default="pidsmcb", choices=controllers.names(), metavar="C",
                   help="the law whose gains are scheduled (default pidsmcb)")
    p.add_argument("--params", default=None, metavar="a,b", help="gains to schedule (default: the preset's)")
    p.add_argument("--levels", default=None, metavar="LO:HI:STEP",
                   help="training levels in %% of the maximum torque: LO:HI:STEP (inclusive) or a "
                        "comma list (default: the preset's, Ch 3: 110 levels over 0..11)")
    p.add_argument("--test-levels", default=None, metavar="A,B,...",
                   help="held-out levels (default Ch 3: 1.75,2.85,7.55,9.35,10.82)")
    p.add_argument("--models", default="anfis,mlp", metavar="M,...", help="anfis, mlp or both")
    p.add_argument("--mf", default="gauss2mf", metavar="MF",
                   help=f"ANFIS membership function: one of {', '.join(MEMBERSHIP_FUNCTIONS)} or all")
    p.add_argument("--n-mfs", type=int, default=10, metavar="M", help="MFs per input (default 10)")
    p.add_argument("--epochs", type=int, default=300, metavar="E", help="ANFIS epochs (default 300)")
    p.add_argument("--natural", action="store_true",
                   help="ANFIS fits the gains' natural values, as MATLAB's anfis in the thesis "
                        "(default: log values, so a scheduled gain stays positive; the MLP fits "
                        "natural values either way)")
    p.add_argument("--budget", type=int, default=1500, metavar="N",
                   help="PSO evaluations per level (default 1500: 30 particles x 50 iterations)")
    p.add_argument("--population", type=int, default=30, metavar="P", help="PSO particles (default 30)")
    p.add_argument("--seed", type=int, default=0, metavar="K", help="PSO seed (default 0)")
    p.add_argument("--t1", type=float, default=None, help="final time [s] (default: the scenario's)")
    p.add_argument("--dt", type=float, default=None, help="step [s] (default: the scenario's)")
    p.add_argument("--block-size", type=int, default=None, metavar="L",
                   help="levels per batched computation (default all; resume keeps finished blocks)")
    p.add_argument("--out", default="results/schedule", metavar="DIR", help="output folder")
    p.add_argument("--resume", action="store_true", help="keep the levels a previous run finished")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _parse_levels(flag, text, usage_error):
    text = text.strip()
    try:
        if ":" in text:
            lo, hi, step = (float(v) for v in text.split(":"))
            if not (step > 0 and hi >= lo):
                raise ValueError
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            return list(np.round(lo + step * np.arange(n), 10))
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise usage_error(f"{flag} expects LO:HI:STEP with STEP > 0 and HI >= LO, or a comma list "
                          f"of numbers, got {text!r}") from None
    if not values or not all(math.isfinite(v) and v >= 0 for v in values):
        raise usage_error(f"{flag}: levels must be finite percentages >= 0, got {text!r}")
    return values


def _preset(args):
    from ..schedule import THESIS_DATASETS

    for name, preset in THESIS_DATASETS.items():
        if preset["scenario"] == args.scenario and preset["controller"] == args.controller:
            return name, preset
    return None, None


_TRAINING_GAINS = {"2.6.1": ("K_w", "phi", "lam1"), "3.3.1": ("K_w", "phi")}
_PRINTED_MF = {"primf": "pimf", "dsimf": "dsigmf"}  # the thesis's labels (docs/thesis-readings.md)


def _thesis_training(preset_tables):
    """{table: {mf: {gain: training error}}} of the thesis's training-error tables."""
    from ..thesis.tables import tables as thesis_tables

    out = {}
    for tid in preset_tables or ():
        if tid not in _TRAINING_GAINS:
            continue
        gains = _TRAINING_GAINS[tid]
        for row in thesis_tables()[tid]["rows"]:
            values = row["values"][-len(gains):]
            out.setdefault(tid, {})[_PRINTED_MF.get(row["label"], row["label"])] = dict(zip(gains, values))
    return out


def _thesis_comparison(preset_tables):
    from ..thesis.tables import tables as thesis_tables

    for tid in preset_tables or ():
        if tid in ("3.4.6", "3.5.5"):
            table = thesis_tables()[tid]
            return tid, {float(r["label"]): dict(zip(table["columns"], r["values"])) for r in table["rows"]}
    return None, {}


def cmd_schedule(args, usage_error) -> int:
    import jax

    from .. import networks, schedule, stats, tune
    from .tune import parse_names

    from . import checks as check

    check.at_least("--seed", args.seed, 0)
    check.at_least("--block-size", args.block_size, 1)
    check.output_dir("--out", args.out)
    preset_name, preset = _preset(args)
    preset = preset or {}
    params = args.params or ",".join(preset.get("params", ()))
    if not params:
        raise usage_error(f"--params is needed: {args.controller} on {args.scenario} is not a thesis "
                          "data set with default parameters")
    levels = (_parse_levels("--levels", args.levels, usage_error) if args.levels
              else list(preset.get("levels", np.linspace(0.0, 11.0, 110))))
    test_levels = (_parse_levels("--test-levels", args.test_levels, usage_error) if args.test_levels
                   else list(preset.get("test_levels", ())))
    models = parse_names("--models", args.models, ("anfis", "mlp"), "models", usage_error)
    mfs = list(networks.MEMBERSHIP_FUNCTIONS) if args.mf == "all" else parse_names(
        "--mf", args.mf, tuple(networks.MEMBERSHIP_FUNCTIONS), "membership functions", usage_error)
    for flag, value, low in (("--budget", args.budget, 1), ("--population", args.population, 2),
                             ("--epochs", args.epochs, 1), ("--n-mfs", args.n_mfs, 2)):
        if value < low:
            raise usage_error(f"{flag} must be an integer >= {low}, got {value}")
    for flag, value in (("--t1", args.t1), ("--dt", args.dt)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise usage_error(f"{flag} must be a number > 0, got {value}")
    if args.t1 is not None and args.dt is not None and args.dt >= args.t1:
        raise usage_error(f"--dt ({args.dt}) must be smaller than --t1 ({args.t1})")
    n_iters = args.budget // args.population
    if n_iters < 1:
        raise usage_error(f"--budget {args.budget} is less than one iteration of "
                          f"{args.population} particles")
    out = Path(args.out)
    if args.resume and not (out / "dataset.progress.json").is_file():
        raise usage_error(f"--resume: {out / 'dataset.progress.json'} does not exist "
                          "(drop --resume to start afresh)")
    try:
        (out / "models").mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise usage_error(f"--out {args.out}: cannot create the folder ({err.strerror})") from None
    options = dict(preset.get("options", {}))
    print(f"schedule: {args.controller} on {args.scenario}, {params} at {len(levels)} levels + "
          f"{len(test_levels)} test levels, PSO {args.population} x {n_iters} per level"
          + (f" (thesis data set {preset_name})" if preset_name else ""))
    ds = schedule.dataset(args.scenario, args.controller, params.split(","), levels,
                          test_levels=test_levels, tuner=tune.PSO(n_particles=args.population),
                          n_iters=n_iters, seed=args.seed, bounds=preset.get("bounds"),
                          t1=args.t1, dt=args.dt, block_size=args.block_size,
                          checkpoint=str(out / "dataset.progress.json"), resume=args.resume,
                          progress=False if args.no_progress else None, **options)
    ds.save(str(out))
    key = jax.random.key(args.seed)
    training = {"anfis": {}, "mlp": {}}
    trained = {}
    if "anfis" in models:
        primary = "gauss2mf" if "gauss2mf" in mfs else mfs[0]  # the thesis's choice for the laws
        for mf in mfs:
            anfis, rmse = schedule.train_anfis(ds, mf=mf, n_mfs=args.n_mfs, epochs=args.epochs,
                                               log=not args.natural)
            training["anfis"][mf] = rmse
            if mf == primary:
                trained["ANFIS"] = anfis
                for gain, m in anfis.items():
                    networks.save_model(str(out / "models" / f"anfis_{mf}_{gain}.eqx"), m)
    if "mlp" in models:
        mlp, rmse = schedule.train_mlp(ds, key=key)
        training["mlp"] = rmse
        trained["NN"] = mlp
        networks.save_model(str(out / "models" / "mlp.eqx"), mlp)
    thesis_training = _thesis_training(preset.get("tables"))
    (out / "training.json").write_text(json.dumps(dict(
        training_rmse=training, anfis_targets="natural" if args.natural else "log", n_mfs=args.n_mfs, epochs=args.epochs, thesis=thesis_training,
        least_error_mf={g: min(training["anfis"], key=lambda mf: training["anfis"][mf][g])
                        for g in ds.params} if training["anfis"] else {}), indent=1))
    result = dict(dataset=len(ds.levels), test_levels=list(map(float, ds.held_out.levels)))
    if ds.test.any():
        controllers = {name: schedule.scheduled(ds, m) for name, m in trained.items()}
        rows = schedule.compare(ds, controllers)
        tid, thesis_rows = _thesis_comparison(preset.get("tables"))
        for r in rows:
            r["thesis"] = thesis_rows.get(round(r["level"], 2))
        (out / "comparison.json").write_text(json.dumps(dict(rows=rows, thesis_table=tid), indent=1))
        (out / "comparison.md").write_text(_comparison_md(rows, ds.params, list(controllers), tid))
        groups = schedule.anova_groups(rows, list(controllers))
        if len(groups) >= 2 and len(rows) >= 2:
            a = stats.anova1(*groups.values())
            (out / "anova.json").write_text(json.dumps(dict(groups=groups, **a.as_dict()), indent=1))
            _anova_figure(groups, a, out / "anova.png")
            result.update(F=a.F, p=a.p)
        print((out / "comparison.md").read_text())
    for mf, rmse in training["anfis"].items():
        print(f"ANFIS {mf:9s} training RMSE " + ", ".join(f"{g} {v:.3g}" for g, v in rmse.items()))
    if training["mlp"]:
        print("MLP             training RMSE " + ", ".join(f"{g} {v:.3g}" for g, v in training["mlp"].items()))
    print(f"wrote {out}/dataset.json, dataset.csv, training.json"
          + (", comparison.json, comparison.md, anova.json, anova.png" if ds.test.any() else "")
          + ", models/")
    return 0


def _comparison_md(rows, params, names, tid) -> str:
    head = ["level %", *[f"{p} (PSO)" for p in params], "J (PSO)"]
    for n in names:
        head += [*[f"{p} ({n})" for p in params], f"J ({n})"]
    if tid:
        head.append(f"thesis J / J_NN / J_ANF (Table {tid})")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['level']:g}", *[f"{r['pso'][p]:.4g}" for p in params], f"{r['J_pso']:.3g}"]
        for n in names:
            cells += [*[f"{r[n][p]:.4g}" for p in params], f"{r['J_' + n]:.3g}"]
        if tid:
            t = r.get("thesis") or {}
            vals = [t.get(k) for k in ("Objective Function Value (J)", "J", "J_{NN}",
                                       "Objective Function Value (J_{ANF})", "J_{ANF}")]
            cells.append(" / ".join(f"{v:.3g}" for v in vals if v is not None))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _anova_figure(groups, a, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..stats import anova_boxplot

    fig, ax = plt.subplots(figsize=(5, 3.5))
    anova_boxplot(list(groups.values()), list(groups), ax=ax, ylabel="J at the test levels",
                  title=f"one-way ANOVA: F = {a.F:.3g}, p = {a.p:.3g}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
