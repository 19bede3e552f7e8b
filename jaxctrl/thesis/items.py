"""The items of `jaxctrl reproduce`: each re-runs one experiment of the thesis, regenerates the
tables it covers beside the printed values, and draws its figures.

An item's `run(mode, out)` returns a JSON-able result (figures are written under `out/figures`,
downsampled traces under `out/data`); `format(result)` renders its report section. `Mode`
holds the horizons and budgets (`QUICK`, `FULL`); the report states the one used.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable

import numpy as np

from . import figures
from .tables import tables as thesis_tables


@dataclasses.dataclass(frozen=True)
class Mode:
    name: str
    study_budget: int  # evaluations per tuning (Ch 2-3 tables)
    study_t1: float
    schedule_budget: int  # evaluations per level (the scheduling data sets)
    schedule_t1: float
    compare_t1: float  # the Ch 4-5 comparison grid
    compare_dt: float
    compare_substeps: int
    figure_t1: float  # the Ch 2-3 overlays
    tuner_budget: int  # the convergence figures
    chatter_t1: float  # the fair chattering test
    chatter_particles: int
    chatter_iters: int
    chatter_weights: tuple
    printed_t1: float  # the printed observer-based laws
    reaching_t1: float
    lab_t1: float
    seeds: int = 1  # the tunings' seeds, each from a random point of the box

    def describe(self) -> str:
        return (f"{self.name}: tunings {self.study_budget} evaluations over {self.study_t1:g} s, "
                f"{self.seeds} seed{'s' if self.seeds > 1 else ''} from random starts; "
                f"scheduling data sets {self.schedule_budget} evaluations per level over "
                f"{self.schedule_t1:g} s; Ch 4-5 comparisons 0..{self.compare_t1:g} s sampled at "
                f"{self.compare_dt:g} s (RK4 at {self.compare_dt / self.compare_substeps:g} s); "
                f"Ch 2-3 figures over {self.figure_t1:g} s; chattering test PSO "
                f"{self.chatter_particles} x {self.chatter_iters} over {self.chatter_t1:g} s at "
                f"weights {list(self.chatter_weights)}")


QUICK = Mode("quick", study_budget=30, study_t1=2.0, schedule_budget=15, schedule_t1=1.5,
             compare_t1=3.0, compare_dt=1e-4, compare_substeps=1, figure_t1=5.0, tuner_budget=120,
             chatter_t1=1.0, chatter_particles=6, chatter_iters=3, chatter_weights=(0.1, 1.0),
             printed_t1=0.5, reaching_t1=3.0, lab_t1=5.0, seeds=2)
FULL = Mode("full", study_budget=1500, study_t1=5.0, schedule_budget=1500, schedule_t1=5.0,
            compare_t1=30.0, compare_dt=1e-4, compare_substeps=5, figure_t1=10.0, tuner_budget=1500,
            chatter_t1=3.0, chatter_particles=16, chatter_iters=12,
            chatter_weights=(0.01, 0.1, 1.0), printed_t1=10.0, reaching_t1=5.0, lab_t1=30.0,
            seeds=5)


# the notebooks' size in the test suite: a few seconds of simulated time, one PSO iteration
TINY = dataclasses.replace(QUICK, name="tiny", study_budget=15, study_t1=1.2, schedule_budget=15,
                           schedule_t1=1.2, compare_t1=0.5, figure_t1=2.0, tuner_budget=30,
                           chatter_t1=0.3, chatter_particles=4, chatter_iters=1,
                           chatter_weights=(1.0,), printed_t1=0.2, reaching_t1=1.0, lab_t1=1.0,
                           seeds=1)


@dataclasses.dataclass(frozen=True)
class Item:
    id: str
    chapter: int
    title: str
    tables: tuple  # the thesis tables it regenerates
    run: Callable  # (mode, out: Path) -> dict
    format: Callable  # (result, mode) -> markdown
    seconds: tuple  # expected (quick, full) seconds on a 2-core CPU
    input_tables: tuple = ()  # tables that are input data, shown beside the values used
    figure_labels: tuple = ()  # the thesis figure each of its figures stands for (figures.EXTRA: none)


def jsonable(x):
    """Arrays to lists, numpy scalars to floats, recursively."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray) or hasattr(x, "__array__") and not isinstance(x, (str, bytes)):
        arr = np.asarray(x)
        return arr.item() if arr.ndim == 0 else arr.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def _fig(out: Path, name: str) -> str:
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return f"figures/{name}.png"


def _save_traces(out: Path, item_id: str, traces: dict):
    (out / "data").mkdir(parents=True, exist_ok=True)
    arrays = {}
    for label, tr in traces.items():
        arrays.update(tr.arrays(label))
    np.savez_compressed(out / "data" / f"{item_id}.npz", **arrays)


def _figure_lines(result) -> list[str]:
    return [f"![{f}]({f})" for f in result.get("figures", [])]


# --- Ch 2-3 tuning tables (jaxctrl.thesis.study) ----------------------------------------------
def _printed_gains(table_id, cost, percent):
    """{label: value} of the printed column matching this tuning (criterion or level)."""
    tab = thesis_tables().get(table_id)
    if tab is None:
        return {}
    cols = tab["columns"]
    level = 10.0 if percent is None else percent
    candidates = [cost.upper(), {5.0: "5%dis", 7.5: "7.5%dis", 10.0: "10%dis"}.get(level)]
    for col in candidates:
        if col in cols:
            j = cols.index(col)
            return {r["label"]: r["values"][j] for r in tab["rows"]
                    if not r["label"].lower().startswith("objective")}
    for row in tab["rows"]:  # level tables (2.7.3, 2.7.4): one row per level
        try:
            if float(row["label"]) == level:
                return {c: v for c, v in zip(cols, row["values"]) if c != "J"}
        except ValueError:
            continue
    return {}


def _study_item(key, chapter, title, tids, seconds):
    def run(mode, out):
        from . import study

        budget = mode.schedule_budget if key == "scheduling" else mode.study_budget
        t1 = mode.schedule_t1 if key == "scheduling" else mode.study_t1
        res = study.run_study(budget, t1, (key,), seed=0, seeds=mode.seeds)
        result = jsonable({"rows": res[key]})
        if key == "scheduling":
            path = _fig(out, "anova_scheduling")
            figures.anova_boxes(_anova_panels(result["rows"]), out / path,
                                "J of PSO, NN and ANFIS over the test levels (Fig 3.15)")
            result["figures"] = [path]
        return result

    def fmt(result, mode):
        if key == "scheduling":
            from .study import _format_scheduling

            return "\n".join([*_format_scheduling(result["rows"]), "", *_figure_lines(result)])
        lines = ["| table | controller | criterion | tuner | dist % | J (jaxctrl) | J (printed) | "
                 "gains (jaxctrl) | gains (printed) |", "|---|---|---|---|---|---|---|---|---|"]
        for r in result["rows"]:
            ours = ", ".join(f"{k}={v:.4g}" for k, v in r["best_params"].items())
            printed = _printed_gains(r["thesis_table"], r["cost"], r["percent"])
            printed = ", ".join(f"{k}={v:.4g}" if isinstance(v, (int, float)) else f"{k}={v}"
                                for k, v in printed.items()) or "-"
            j = "-" if r["thesis_j"] is None else f"{r['thesis_j']:.4g}"
            pct = "10" if r["percent"] is None else f"{r['percent']:g}"
            lines.append(f"| {r['thesis_table']} | {r['controller']} | {r['cost'].upper()} | "
                         f"{r['tuner']} | {pct} | {r['best_cost']:.4g} | {j} | {ours} | {printed} |")
        return "\n".join(lines)

    return Item(f"study.{key}", chapter, title, tids, run, fmt, seconds,
                figure_labels=("Fig 3.15",) if key == "scheduling" else ())


def _anova_panels(rows) -> dict:
    """Fig 3.15's groups: jaxctrl's J per approach over the test levels for each comparison
    table, and the thesis's own Table 3.5.5."""
    panels = {}
    for table in sorted({r["table"] for r in rows if r["kind"] == "comparison"}):
        sel = [r for r in rows if r["kind"] == "comparison" and r["table"] == table]
        panels[f"jaxctrl, Table {table}"] = {k: [r[f"J_{k if k != 'PSO' else 'pso'}"] for r in sel]
                                             for k in ("PSO", "NN", "ANFIS")}
    printed = thesis_tables()["3.5.5"]
    cols = printed["columns"]
    panels["printed, Table 3.5.5"] = {
        name: [r["values"][cols.index(col)] for r in printed["rows"]]
        for name, col in (("PSO", "J"), ("NN", "J_{NN}"), ("ANFIS", "J_{ANF}"))}
    return panels


# --- Ch 4-5 comparisons (jaxctrl.thesis.compare) ---------------------------------------------
def _compare_item(item_id, chapter, scenario, names, tids, figs, seconds):
    def run(mode, out):
        from . import compare

        res = compare.run_comparison(scenario, names, t1=mode.compare_t1, dt=mode.compare_dt,
                                     substeps=mode.compare_substeps, traces=True)
        traces = {n: e.pop("trace") for n, e in res["controllers"].items()}
        for e in res["controllers"].values():
            e.pop("tau", None)
        _save_traces(out, item_id, traces)
        paths = [_fig(out, f"{item_id}_overlay"), _fig(out, f"{item_id}_mse_time"),
                 _fig(out, f"{item_id}_torque_box")]
        title = f"{', '.join(names)} on {scenario}"
        figures.overlay(traces, out / paths[0], f"{title} ({figs[0]})")
        figures.mse_against_time(traces, out / paths[1], f"MSE against time ({figs[1]})")
        figures.torque_boxplot(traces, out / paths[2], f"control torque ({figs[2]})")
        return jsonable({"comparison": res, "figures": paths})

    def fmt(result, mode):
        from .compare import format_table

        return "\n".join([format_table(result["comparison"]), "", *_figure_lines(result)])

    return Item(item_id, chapter, f"{', '.join(n.upper() for n in names)} on {scenario}", tids,
                run, fmt, seconds, figure_labels=tuple(figs))


# --- Ch 2-3 figures: overlays of controllers and disturbance levels ---------------------------
def _overlay_item(item_id, chapter, groups, seconds, title):
    """groups: [(figure label, scenario, [(label, controller, scenario overrides)])]."""
    def run(mode, out):
        from .. import controllers, metrics, scenarios
        from ..simulate import simulate

        paths, rows = [], []
        for k, (label, scenario, members) in enumerate(groups):
            traces = {}
            for name, ctrl_name, overrides in members:
                scn = scenarios.make(scenario, t1=mode.figure_t1, **overrides)
                traj = simulate(scn, controllers.make(ctrl_name, scn.plant), save_every=10)
                traces[name] = figures.Trace.of(traj)
                rows.append(dict(figure=label, scenario=scenario, member=name, status=int(traj.status),
                                 iste=float(np.sum(metrics.iste(traj.ts, traj.error))),
                                 tv=float(np.sum(metrics.total_variation(traj.ts, traj.tau))),
                                 tail_rms=float(np.sqrt(np.mean(metrics.tail_rms(traj.ts, traj.error) ** 2)))))
            _save_traces(out, f"{item_id}_{k}", traces)
            paths.append(_fig(out, f"{item_id}_{k}"))
            figures.overlay(traces, out / paths[-1], f"{label}: {scenario}")
        return {"rows": rows, "figures": paths}

    def fmt(result, mode):
        lines = ["| figure | scenario | controller / level | status | ISTE | tail RMS error |",
                 "|---|---|---|---|---|---|"]
        for r in result["rows"]:
            lines.append(f"| {r['figure']} | {r['scenario']} | {r['member']} | {r['status']} | "
                         f"{r['iste']:.3g} | {r['tail_rms']:.3g} |")
        return "\n".join([*lines, "", *_figure_lines(result)])

    return Item(item_id, chapter, title, (), run, fmt, seconds,
                figure_labels=tuple(label for label, _, _ in groups))


def _convergence_item(item_id, chapter, scenario, controller, params, bounds, seconds):
    def run(mode, out):
        import jax

        from .. import scenarios, tune

        scn = scenarios.make(scenario, t1=mode.study_t1)
        obj = tune.objective(scn, controller, params, bounds=bounds)
        tuners = {"pso": tune.PSO(n_particles=15), "ga": tune.GA(population=15),
                  "nelder_mead": tune.NelderMead(n_starts=1), "gradient": tune.Gradient(n_starts=2)}
        histories, rows = {}, []
        for name, tuner in tuners.items():
            n_iters = max(1, mode.tuner_budget // tuner.population_size(obj.dim))
            r = tune.run(tuner, obj, jax.random.key(0), n_iters, progress=False, step_check=False,
                         start="random")  # no tuner starts from the tuned defaults
            histories[name] = r.history
            rows.append(dict(tuner=name, best_cost=r.best_cost, n_evals=r.n_evals,
                             run_s=r.wall_s, compile_s=r.compile_s, best_params=r.best_params))
        path = _fig(out, item_id)
        figures.convergence(histories, out / path, f"{controller} on {scenario}: ISTE")
        return jsonable({"rows": rows, "figures": [path]})

    def fmt(result, mode):
        lines = ["| tuner | best ISTE | evaluations | run s | compile s |", "|---|---|---|---|---|"]
        for r in result["rows"]:
            lines.append(f"| {r['tuner']} | {r['best_cost']:.4g} | {r['n_evals']} | "
                         f"{r['run_s']:.2f} | {r['compile_s']:.2f} |")
        return "\n".join([*lines, "", *_figure_lines(result)])

    return Item(item_id, chapter, f"tuners' convergence: {controller} on {scenario}", (), run,
                fmt, seconds, figure_labels=(figures.EXTRA,))
