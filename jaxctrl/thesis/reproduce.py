"""`jaxctrl reproduce`: every thesis table and figure kind from one command, beside the
printed values, with the claims tested (`reproduce(selection, out, quick)`).

Selection: "all", "chapter2" ... "chapter5", or table numbers ("4.8.3"); each picks the items
(`ITEMS`) that cover it. Each finished item is written to DIR/items/<id>.json at once, so an
interrupted run resumes with the finished items kept (a file from another mode or jaxctrl
version is run again). Writes DIR/report.md (tables, figures, claims), DIR/report.json,
DIR/claims.md, DIR/claims.json and DIR/figures/*.png.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from . import (experiments, observer_item, offline_weights, other_readings, printed_bounds,
               robustness_item)
from .claims import claims, claims_json, format_claims
from .figures import EXTRA
from .items import FULL, QUICK, _compare_item, _convergence_item, _overlay_item, _study_item, jsonable
from .tables import tables as thesis_tables

_ARM = dict(Kp=(1.0, 1e5), Ki=(0.0, 1e5), Kd=(1.0, 1e4), K_w=(1.0, 1e7), phi=(1e-3, 10.0))
_LEVELS = [(f"{p:g} %", "bsmc", dict(disturbance_percent=p)) for p in (0, 10, 20, 30, 40, 50)]
_PID_LEVELS = [(f"PID {p:g} %", "pid", dict(disturbance_percent=p)) for p in (0, 10, 20, 30, 40)]
_CH3 = [(n, n, {}) for n in ("pid", "smc", "smcb", "pidsmcb", "nn_apidsmcb", "anfis_apidsmcb")]

ITEMS = [
    _study_item("single_pd_pid", 2, "PD and PID: Nelder-Mead, GA, PSO on IATE, ISE, ISTE",
                ("2.3.1", "2.3.2", "2.3.3", "2.3.4", "2.7.1", "2.7.2"), (30.0, 720.0)),
    _study_item("single_levels", 2, "PID over 0-50 % disturbances (GA all criteria, PSO ISTE)",
                ("2.3.5", "2.3.6", "2.3.7", "2.3.8", "2.3.9", "2.7.3"), (20.0, 880.0)),
    _study_item("bsmc_levels", 2, "BSMC over 0-50 % disturbances", ("2.7.4",), (6.0, 150.0)),
    _overlay_item("figures.chapter2", 2, [
        ("Fig 2.15", "single_link_ch2", [(n, n, {}) for n in ("pd", "pid", "bsmc", "absmc")]),
        ("Figs 2.3-2.8", "single_link_ch2", _PID_LEVELS),
        ("Figs 2.12-2.14", "single_link_ch2", _LEVELS)],
        (5.0, 10.0), "the single link: PD, PID, BSMC, ABSMC; PID and BSMC over the disturbance levels"),
    _convergence_item("convergence.chapter2", 2, "single_link_ch2", "pid", ["Kp", "Ki", "Kd"],
                      dict(Kp=(1e-2, 1e5), Ki=(0.0, 1e5), Kd=(0.1, 1e4)), (11.0, 40.0)),
    _study_item("scheduling", 3, "learned gain scheduling: ANFIS training error, PSO / NN / "
                "ANFIS J at the test levels", ("2.6.1", "3.3.1", "3.4.6", "3.5.5"),
                (70.0, 2910.0)),
    _study_item("two_link_pid", 3, "2-DOF PID on IATE, ISE, ISTE at 5 % and 10 %",
                ("3.4.1", "3.4.2"), (17.0, 570.0)),
    _study_item("two_link_smc", 3, "2-DOF SMC, SMCB, PIDSMCB at 5, 7.5, 10 % and PID",
                ("3.4.3", "3.4.4", "3.4.5"), (22.0, 1120.0)),
    _study_item("two_link_tuners", 3, "2-DOF PIDSMCB: Nelder-Mead, GA, PSO", (), (12.0, 440.0)),
    _study_item("three_link_pid", 3, "3-DOF PID", ("3.5.1",), (11.0, 200.0)),
    _study_item("three_link_smc", 3, "3-DOF SMC, SMCB, PIDSMCB at 5, 7.5, 10 %",
                ("3.5.2", "3.5.3", "3.5.4"), (37.0, 1800.0)),
    _overlay_item("figures.chapter3", 3, [
        ("Figs 3.4-3.10", "two_link_ch3", _CH3), ("Figs 3.12-3.14", "three_link_ch3", _CH3),
        (f"{EXTRA}: PIDSMCB at 5, 7.5, 10 %", "two_link_ch3",
         [(f"{p:g} %", "pidsmcb", dict(disturbance_percent=p)) for p in (5.0, 7.5, 10.0)])],
        (25.0, 40.0), "the 2- and 3-DOF arms: PID, SMC, SMCB, PIDSMCB and the scheduled laws"),
    _convergence_item("convergence.chapter3", 3, "two_link_ch3", "pidsmcb",
                      ["Kp", "Ki", "Kd", "K_w", "phi"], _ARM, (19.0, 110.0)),
    _compare_item("compare.4.5", 4, "otdirm_ch4_smc", ["smc", "nnsmc", "nnaosmc"], ("4.5.1",),
                  ("Figs 4.5-4.10", "Figs 4.11-4.13", EXTRA), (10.0, 50.0)),
    experiments.INPUT_4_8_1,
    _compare_item("compare.4.8", 4, "otdirm_ch4", ["bsmc", "nnbsmc", "nnaobsmc"],
                  ("4.8.2", "4.8.3", "4.8.4"), ("Figs 4.16-4.24", "Figs 4.25-4.27", "Figs 4.28-4.30"),
                  (8.0, 60.0)),
    _compare_item("compare.4.12", 4, "otdirm_ch4", ["ibsmc", "nnibsmc", "nnaoibsmc"],
                  ("4.12.1", "4.12.2", "4.12.3"), ("Figs 4.39-4.47", "Figs 4.48-4.50", "Figs 4.51-4.53"),
                  (9.0, 70.0)),
    experiments.PRINTED_LAWS, experiments.LAB, experiments.CHATTERING,
    _compare_item("compare.5.5", 5, "otdirm_ch5", ["tsmc", "nntsmc", "nnaotsmc"],
                  ("5.5.1", "5.5.2", "5.5.3"), ("Figs 5.3-5.11", "Figs 5.12-5.14", "Figs 5.15-5.17"),
                  (9.0, 40.0)),
    _compare_item("compare.5.9", 5, "otdirm_ch5", ["btsmc", "nnbtsmc", "nnaobtsmc"],
                  ("5.9.1", "5.9.2", "5.9.3"), ("Figs 5.20-5.28", "Figs 5.29-5.31", "Figs 5.32-5.34"), (10.0, 50.0)),
    _compare_item("compare.5.13", 5, "otdirm_ch5", ["ibtsmc", "nnibtsmc", "nnaoibtsmc"],
                  ("5.13.1", "5.13.2", "5.13.3"), ("Figs 5.37-5.45", "Figs 5.46-5.48", "Figs 5.49-5.51"),
                  (12.0, 70.0)),
    experiments.REACHING,
    printed_bounds.item(), other_readings.CH3_DISTURBANCE, other_readings.CH45_PRINTED,
    observer_item.OBSERVER_CONVERGENCE, robustness_item.ROBUSTNESS, offline_weights.OFFLINE_WEIGHTS,
]
ITEM_IDS = [item.id for item in ITEMS]


def select(selection) -> list:
    """The items for "all", "chapterN" or table numbers (a ValueError names what is valid)."""
    selection = list(selection) or ["all"]
    valid_tables = set(thesis_tables())
    covered = {t for item in ITEMS for t in item.tables}
    chosen = []
    for sel in selection:
        if sel == "all":
            picked = ITEMS
        elif sel in ("chapter2", "chapter3", "chapter4", "chapter5"):
            picked = [i for i in ITEMS if i.chapter == int(sel[-1])
                      or (sel == "chapter2" and i.id == "study.scheduling")]
        elif sel in ITEM_IDS:
            picked = [i for i in ITEMS if i.id == sel]
        elif sel in valid_tables:
            if sel not in covered:
                raise ValueError(f"reproduce: table {sel} is in the thesis but no item covers it")
            picked = [i for i in ITEMS if sel in i.tables]
        else:
            raise ValueError(f"reproduce: unknown selection {sel!r}; valid are all, chapter2, "
                             f"chapter3, chapter4, chapter5, a table number ({', '.join(sorted(valid_tables, key=_key))}) "
                             f"or an item ({', '.join(ITEM_IDS)})")
        chosen += [i for i in picked if i not in chosen]
    return [i for i in ITEMS if i in chosen]


def _key(table_id):
    return tuple(int(x) for x in table_id.split("."))


def expected_seconds(items, quick: bool) -> float:
    return sum(item.seconds[0 if quick else 1] for item in items)


def _signature(item, mode):
    from .._version import __version__

    return dict(item=item.id, mode=mode.name, jaxctrl_version=__version__)


_COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration",
                   "/jax/core/compile/jaxpr_to_mlir_module_duration",
                   "/jax/core/compile/backend_compile_duration")
_compile_seconds = [0.0]  # tracing, lowering and XLA compilation since the listener started
_listening = []


def _compile_clock() -> float:
    """Seconds JAX has spent compiling so far in this process (`jax.monitoring` events)."""
    if not _listening:
        import jax.monitoring

        def listen(name, seconds, **kwargs):
            if name in _COMPILE_EVENTS:
                _compile_seconds[0] += seconds

        jax.monitoring.register_event_duration_secs_listener(listen)
        _listening.append(listen)
    return _compile_seconds[0]


def _atomic_write(path: Path, text: str):
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def reproduce(selection=("all",), out="results/reproduce", quick=False, progress=True,
              command="jaxctrl reproduce", mode=None) -> dict:
    """Run the selected items into `out` (resuming finished ones); returns the report dict.
    mode: an `items.Mode` in place of QUICK / FULL (e.g. smaller still, for a notebook)."""
    items = select(selection)
    mode = (QUICK if quick else FULL) if mode is None else mode
    out = Path(out)
    (out / "items").mkdir(parents=True, exist_ok=True)
    results, timings, compile_times, resumed = {}, {}, {}, []
    from tqdm import tqdm

    bar = tqdm(items, desc="reproduce", unit="item", disable=not progress, file=sys.stderr)
    for item in bar:
        bar.set_postfix_str(item.id)
        path = out / "items" / f"{item.id}.json"
        if path.is_file():
            saved = json.loads(path.read_text())
            if saved.get("signature") == _signature(item, mode):
                results[item.id], timings[item.id] = saved["result"], saved["seconds"]
                compile_times[item.id] = saved.get("compile_seconds")
                resumed.append(item.id)
                continue
        start, compiling = time.perf_counter(), _compile_clock()
        result = jsonable(item.run(mode, out))
        timings[item.id] = time.perf_counter() - start
        compile_times[item.id] = _compile_clock() - compiling
        results[item.id] = result
        _atomic_write(path, json.dumps(dict(signature=_signature(item, mode), result=result,
                                            seconds=timings[item.id],
                                            compile_seconds=compile_times[item.id]), default=float))
    bar.close()
    found = claims(results, mode.name)
    report = dict(command=command, mode=mode.name, mode_description=mode.describe(),
                  selection=list(selection), items=[i.id for i in items], resumed=resumed,
                  seconds=timings, total_seconds=sum(timings.values()),
                  compile_seconds=compile_times,
                  run_seconds={k: None if compile_times.get(k) is None else v - compile_times[k]
                               for k, v in timings.items()},
                  machine=dict(python=platform.python_version(), platform=platform.platform(),
                               cpus=os.cpu_count()),
                  results=results, claims=found)
    _atomic_write(out / "report.json", json.dumps(report, indent=1, default=float))
    claims_md = format_claims(found, command)
    _atomic_write(out / "claims.md", claims_md + "\n")
    _atomic_write(out / "claims.json", json.dumps(claims_json(found), indent=1, ensure_ascii=False))
    _atomic_write(out / "report.md", format_report(items, results, report, mode, claims_md))
    return report


def saved(selection, folder):
    """The selected items of a finished run in `folder` (its report.json; e.g. the committed
    full run, docs/reproduction), as `reproduce` returns them with the claims judged on those
    items only, and its `Mode` under "mode_object"; None when the folder holds no report."""
    path = Path(folder) / "report.json"
    if not path.is_file():
        return None
    full = json.loads(path.read_text())
    ids = [i.id for i in select(selection) if i.id in full["results"]]
    results = {k: full["results"][k] for k in ids}
    mode = {FULL.name: FULL, QUICK.name: QUICK}.get(full["mode"], QUICK)
    return dict(full, items=ids, results=results, claims=claims(results, mode.name),
                seconds={k: full["seconds"][k] for k in ids},
                total_seconds=sum(full["seconds"][k] for k in ids), mode_object=mode)


def format_report(items, results, report, mode, claims_md) -> str:
    from .._version import __version__

    lines = ["# The thesis re-run by jaxctrl", "",
             f"`{report['command']}` (jaxctrl {__version__}, {mode.describe()}); "
             f"{report['total_seconds']:.0f} s of item time"
             + (f", {len(report['resumed'])} items resumed from an earlier run" if report["resumed"] else "")
             + ".", ""]
    if mode.name == "quick":
        lines += ["**Quick mode**: shorter horizons and budgets than the thesis's (above); the "
                  "numbers show the method, not the thesis's optima.", ""]
    lines += ["## Claims", "", claims_md, ""]
    for chapter in (2, 3, 4, 5):
        chosen = [i for i in items if i.chapter == chapter]
        if not chosen:
            continue
        lines += [f"## Chapter {chapter}", ""]
        for item in chosen:
            tids = ", ".join(dict.fromkeys(item.tables + item.input_tables))
            lines += [f"### {item.title}" + (f" (Tables {tids})" if tids else ""), "",
                      f"item `{item.id}`, {report['seconds'][item.id]:.0f} s"
                      + (f" ({report['compile_seconds'][item.id]:.0f} s compiling)"
                         if report["compile_seconds"].get(item.id) is not None else ""), "",
                      item.format(results[item.id], mode), ""]
    return "\n".join(lines) + "\n"
