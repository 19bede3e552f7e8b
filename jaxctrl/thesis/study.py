"""The thesis's tuning tables re-run at reduced budget, beside the printed values.

`run_study(budget, t1, tables)` re-tunes, with jaxctrl's tuners and objectives:

| key        | thesis tables            | what                                                     |
|------------|--------------------------|----------------------------------------------------------|
| single_pd_pid | 2.3.1-2.3.4, 2.7.1-2.7.2 | PD vs PID x IATE/ISE/ISTE x Nelder-Mead/GA/PSO, single link, 10 % (PSO rows with the 10 % parameter uncertainty of §2.7) |
| single_levels | 2.3.4-2.3.9, 2.7.3    | GA PID x IATE/ISE/ISTE and PSO PID (ISTE) over 0-50 % step disturbances |
| bsmc_levels   | 2.7.4                 | BSMC (ISTE, PSO) over 0-50 %, single link                 |
| two_link_pid  | 3.4.1-3.4.2           | PID x IATE/ISE/ISTE (PSO), 2-DOF arm, 5 % and 10 %        |
| two_link_smc  | 3.4.3-3.4.5           | SMC, SMCB, PIDSMCB (ISTE, PSO) at 5, 7.5, 10 % and PID, 2-DOF arm |
| two_link_tuners | (2.2, Ch 3)         | Nelder-Mead vs GA vs PSO on PIDSMCB (ISTE)                |
| three_link_pid | 3.5.1                | PID (ISTE, PSO), 3-DOF arm, 10 %                          |
| three_link_smc | 3.5.2-3.5.4          | SMC, SMCB, PIDSMCB (ISTE, PSO) at 5, 7.5, 10 %, 3-DOF arm |
| scheduling    | 2.6.1, 3.3.1, 3.4.6, 3.5.5 | the gain-scheduling data sets (`jaxctrl.schedule`) at the study's budget: ANFIS training error per MF type, PSO / NN / ANFIS J at the test levels |

whose rows the claim table judges (`claims.study_verdicts`: ISTE least of the criteria, GA and
PSO over Nelder-Mead, PID over PD, ...). Gains are shared by all joints (one value per
gain) to keep the search small; budgets are a fraction of the thesis's. Absolute J values are
not comparable (the thesis's horizons, references and single-link torque scale are not given,
readings 10-12, docs/thesis-readings.md); the claims' comparisons are.
"""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from .. import scenarios as _scenarios
from ..stats import median_index
from ..tune.ga import GA
from ..tune.nelder_mead import NelderMead
from ..tune.objective import objective as _objective
from ..tune.pso import PSO
from ..tune.parallel import run_repeats
from ..tune.run import run as _run
from .tables import tables as _thesis_tables

CRITERIA = ("iate", "ise", "iste")
SINGLE_BOUNDS = {"Kp": (1e-2, 1e4), "Ki": (1e-2, 1e4), "Kd": (1e-1, 2e3), "lam1": (0.1, 100.0),
                 "K_w": (1.0, 2000.0), "phi": (1e-3, 1.0)}
ARM_BOUNDS = {"Kp": (1.0, 1e4), "Ki": (1.0, 1e4), "Kd": (1.0, 1e4), "lam": (0.1, 2000.0),
              "K_w": (1.0, 1e4), "phi": (1e-3, 2.0)}
TABLES = ("single_pd_pid", "single_levels", "bsmc_levels", "two_link_pid", "two_link_smc",
          "two_link_tuners", "three_link_pid", "three_link_smc", "scheduling")
SMC_LEVELS = {5.0: "5%dis", 7.5: "7.5%dis", 10.0: "10%dis"}
PARAMS = {"pd": ("Kp", "Kd"), "pid": ("Kp", "Ki", "Kd"), "smc": ("lam", "K_w"),  # phi = 1 (2.23)
          "smcb": ("lam", "K_w", "phi"), "pidsmcb": ("Kp", "Ki", "Kd", "K_w", "phi"),
          "bsmc": ("lam1", "K_w", "phi")}


def _tuner(name, budget):
    if name == "nelder_mead":
        return NelderMead(n_starts=1), budget
    size = 15
    return (PSO(n_particles=size) if name == "pso" else GA(population=size)), max(1, budget // size)


def _tune(scenario_name, controller, cost, tuner_name, budget, t1, seed, percent=None, **options):
    """One tuning of a table: over the seeds `seed` (an int or a tuple), every seed from its own
    random point of the box (never from jaxctrl's tuned defaults); best_cost is the median
    seed's, best_costs every seed's."""
    seeds = (seed,) if isinstance(seed, (int, np.integer)) else tuple(seed)
    overrides = {"t1": t1}
    if percent is not None:
        overrides["disturbance_percent"] = percent
    scn = _scenarios.make(scenario_name, **overrides)
    bounds_table = SINGLE_BOUNDS if scenario_name.startswith("single") else ARM_BOUNDS
    params = PARAMS[controller]
    obj = _objective(scn, controller, params, cost=cost, bounds={p: bounds_table[p] for p in params},
                     **options)
    tuner, n_iters = _tuner(tuner_name, budget)
    # share_compiled: every level and criterion of a table reuses one compiled loop
    if len(seeds) == 1:
        res = _run(tuner, obj, jax.random.key(seeds[0]), n_iters, progress=False, step_check=False,
                   share_compiled=True, start="random")
        costs, params_of = [res.best_cost], [res.best_params]
        wall, compile_s, n_evals = res.wall_s, res.compile_s, res.n_evals
    else:
        rep = run_repeats(tuner, obj, jnp.stack([jax.random.key(k) for k in seeds]), n_iters,
                          start="random", share_compiled=True)
        costs = [float(c) for c in rep.best_costs]
        params_of = [obj.named(t) for t in rep.best_thetas]
        wall, compile_s, n_evals = rep.wall_s, rep.compile_s, rep.n_evals  # per seed
    median = median_index(costs)
    return dict(scenario=scenario_name, controller=controller, cost=cost, tuner=tuner_name,
                percent=percent, best_cost=costs[median], best_params=params_of[median],
                best_costs=costs, seeds=list(seeds), n_evals=n_evals, wall_s=wall,
                compile_s=compile_s, **({"uncertainty": options["uncertainty"]}
                                        if "uncertainty" in options else {}))


def _thesis_j(table_id, column):
    """The printed objective value in `column` of a thesis table (None if absent)."""
    tab = _thesis_tables().get(table_id)
    if tab is None:
        return None
    for row in tab["rows"]:
        if row["label"].lower().startswith("objective"):
            cols = tab["columns"]
            return row["values"][cols.index(column)] if column in cols else None
    return None


def _rows(table, budget, t1, seed):
    rows = []
    if table == "single_pd_pid":
        ids = {("pd", "nelder_mead"): "2.3.1", ("pid", "nelder_mead"): "2.3.2",
               ("pd", "ga"): "2.3.3", ("pid", "ga"): "2.3.4", ("pd", "pso"): "2.7.1",
               ("pid", "pso"): "2.7.2"}
        for (ctrl, tuner), tid in ids.items():
            # §2.7 (Tables 2.7.1-2.7.2) tunes with 10 % parameter uncertainty
            extra = dict(uncertainty=0.1, n_uncertain=1) if tuner == "pso" else {}
            for cost in CRITERIA:
                r = _tune("single_link_ch2", ctrl, cost, tuner, budget, t1, seed, **extra)
                r.update(thesis_table=tid, thesis_j=_thesis_j(tid, cost.upper()))
                rows.append(r)
    elif table in ("single_levels", "bsmc_levels"):
        levels = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)
        specs = ([("pid", "ga"), ("pid", "pso")] if table == "single_levels" else [("bsmc", "pso")])
        ga_ids = {0.0: "2.3.5", 10.0: "2.3.4", 20.0: "2.3.6", 30.0: "2.3.7", 40.0: "2.3.8", 50.0: "2.3.9"}
        for ctrl, tuner in specs:
            for level in levels:
                # GA's Tables 2.3.5-2.3.9 give all three criteria (10 %: single_pd_pid's 2.3.4)
                costs = CRITERIA if (tuner == "ga" and level != 10.0) else ("iste",)
                for cost in costs:
                    r = _tune("single_link_ch2", ctrl, cost, tuner, budget, t1, seed, percent=level)
                    if ctrl == "bsmc":
                        tid, j = "2.7.4", _level_j("2.7.4", level)
                    elif tuner == "ga":
                        tid, j = ga_ids[level], _thesis_j(ga_ids[level], cost.upper())
                    else:
                        tid, j = "2.7.3", _level_j("2.7.3", level)
                    r.update(thesis_table=tid, thesis_j=j)
                    rows.append(r)
    elif table == "two_link_pid":
        for level, tid in ((5.0, "3.4.1"), (None, "3.4.2")):
            for cost in CRITERIA:
                r = _tune("two_link_ch3", "pid", cost, "pso", budget, t1, seed, percent=level)
                r.update(thesis_table=tid, thesis_j=_thesis_j(tid, cost.upper()))
                rows.append(r)
    elif table in ("two_link_smc", "three_link_smc"):
        scenario = "two_link_ch3" if table == "two_link_smc" else "three_link_ch3"
        ids = ({"pid": "3.4.2", "smc": "3.4.3", "smcb": "3.4.4", "pidsmcb": "3.4.5"}
               if table == "two_link_smc" else {"smc": "3.5.2", "smcb": "3.5.3", "pidsmcb": "3.5.4"})
        for ctrl, tid in ids.items():
            for level, col in ((None, "ISTE"),) if ctrl == "pid" else SMC_LEVELS.items():
                r = _tune(scenario, ctrl, "iste", "pso", budget, t1, seed,
                          percent=None if level == 10.0 else level)
                r.update(thesis_table=tid, thesis_j=_thesis_j(tid, col))
                rows.append(r)
    elif table == "two_link_tuners":
        for tuner in ("nelder_mead", "ga", "pso"):
            r = _tune("two_link_ch3", "pidsmcb", "iste", tuner, budget, t1, seed)
            r.update(thesis_table="3.4.5", thesis_j=_thesis_j("3.4.5", "10%dis"))
            rows.append(r)
    elif table == "three_link_pid":
        r = _tune("three_link_ch3", "pid", "iste", "pso", budget, t1, seed)
        r.update(thesis_table="3.5.1", thesis_j=_thesis_j("3.5.1", "ISTE"))
        rows.append(r)
    elif table == "scheduling":
        rows = [r for k in seed for r in _scheduling_rows(budget, t1, k)]  # every seed's data sets
    return rows


def _scheduling_rows(budget, t1, seed):
    """Tables 2.6.1, 3.3.1 (ANFIS training RMSE per MF type) and 3.4.6, 3.5.5 (J at the test
    levels: PSO, MLP- and ANFIS-scheduled), from the thesis's data sets at this budget, tuned
    from the random key `seed` (every row carries it, so judges pair seed by seed)."""
    from .. import networks, schedule

    rows = []
    for key, preset in schedule.THESIS_DATASETS.items():
        size = 15
        ds = schedule.dataset(preset["scenario"], preset["controller"], preset["params"],
                              preset["levels"], test_levels=preset["test_levels"],
                              tuner=PSO(n_particles=size), n_iters=max(1, budget // size), seed=seed,
                              bounds=preset.get("bounds"), t1=t1, progress=False,
                              **preset.get("options", {}))
        for mf in networks.MEMBERSHIP_FUNCTIONS:
            models, rmse = schedule.train_anfis(ds, mf=mf)
            tid = {"chapter2": "2.6.1", "chapter3": "3.3.1"}.get(key)
            if tid:
                rows.append(dict(kind="training", seed=seed, table=tid, data_set=key, mf=mf, rmse=rmse))
            if mf == "gauss2mf":
                anfis = models
        if ds.test.any():
            mlp, _ = schedule.train_mlp(ds)
            tid = {"chapter3": "3.4.6", "chapter3_three_link": "3.5.5"}[key]
            for r in schedule.compare(ds, {"NN": schedule.scheduled(ds, mlp),
                                           "ANFIS": schedule.scheduled(ds, anfis)}):
                rows.append(dict(kind="comparison", seed=seed, table=tid, data_set=key, **r))
    return rows


def _level_j(table_id, level):
    tab = _thesis_tables()[table_id]
    j_col = tab["columns"].index("J")
    for row in tab["rows"]:
        if float(row["label"]) == level:
            return row["values"][j_col]
    return None


def _find(rows, **match):
    return [r for r in rows if all(r.get(k) == v for k, v in match.items())]


def run_study(budget: int = 150, t1: float = 2.0, tables=TABLES, seed: int = 0, progress=None,
              seeds: int = 1) -> dict:
    """Re-tune the thesis's tables (see module doc) with `seeds` seeds from `seed` on, each
    from a random point of the box; returns {table: rows}."""
    unknown = [t for t in tables if t not in TABLES]
    if unknown:
        raise ValueError(f"study: unknown table(s) {unknown}; valid tables are {list(TABLES)}")
    if not isinstance(budget, int) or budget < 15:
        raise ValueError(f"study: parameter 'budget' must be an integer >= 15 (one population), got {budget!r}")
    if not (isinstance(t1, (int, float)) and math.isfinite(t1) and t1 > 0):
        raise ValueError(f"study: parameter 't1' must be a finite number > 0, got {t1!r}")
    if not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"study: parameter 'seeds' must be an integer >= 1, got {seeds!r}")
    results = {}
    start = time.perf_counter()
    for table in tables:
        results[table] = _rows(table, budget, t1, tuple(range(seed, seed + seeds)))
        if progress:
            progress(table, time.perf_counter() - start)
    return results


def to_pandas(results: dict):
    """The tuning rows of a study as a DataFrame (the rows of study.csv)."""
    from ..tabular import study_records, to_pandas as frame

    return frame(study_records(results), "study.to_pandas")


def format_tables(results: dict, verdicts=()) -> str:
    """The tables beside the printed ones, then `verdicts` (`claims.study_verdicts(results)`:
    the thesis's claims on these tables)."""
    lines = []
    for table, rows in results.items():
        if table == "orderings":
            continue
        if table == "scheduling":
            lines += _format_scheduling(rows)
            continue
        lines += [f"\n### {table}", "",
                  "| controller | cost | tuner | dist % | J (jaxctrl) | J (thesis) | table | gains (jaxctrl) |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            gains = ", ".join(f"{k}={v:.4g}" for k, v in r["best_params"].items())
            thesis = "-" if r["thesis_j"] is None else f"{r['thesis_j']:.4g}"
            pct = "10" if r["percent"] is None else f"{r['percent']:g}"
            lines.append(f"| {r['controller']} | {r['cost'].upper()} | {r['tuner']} | {pct} | "
                         f"{r['best_cost']:.4g} | {thesis} | {r['thesis_table']} | {gains} |")
    lines += ["", "### the thesis's claims on these tables (the claim table's rules)", ""]
    for o in verdicts:
        lines.append(f"- [{o['verdict']}] {o['section']}: {o['claim']} ({o['evidence']})")
    return "\n".join(lines)


def _format_scheduling(rows) -> list[str]:
    lines = ["\n### scheduling (Tables 2.6.1, 3.3.1: ANFIS training RMSE; 3.4.6, 3.5.5: J)", "",
             "| table | data set | seed | MF | training RMSE per gain |", "|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "training":
            lines.append(f"| {r['table']} | {r['data_set']} | {r.get('seed', 0)} | {r['mf']} | "
                         + ", ".join(f"{g} {v:.3g}" for g, v in r["rmse"].items()) + " |")
    lines += ["", "| table | level % | seed | J (PSO) | J (NN) | J (ANFIS) |", "|---|---|---|---|---|---|"]
    for r in rows:
        if r["kind"] == "comparison":
            lines.append(f"| {r['table']} | {r['level']:g} | {r.get('seed', 0)} | {r['J_pso']:.3g} | "
                         f"{r['J_NN']:.3g} | {r['J_ANFIS']:.3g} |")
    return lines
