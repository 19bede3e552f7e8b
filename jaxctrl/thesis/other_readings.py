"""Readings of the thesis's set-up that jaxctrl's scenarios do not take by default, tried
against the printed numbers.

- `readings.ch3_disturbance`: Ch 3's J hardly moves from 5 to 10 % disturbance (Tables
  3.4.3-3.4.5), where jaxctrl's step of x % of the maximum torque makes J grow with x. The item
  re-runs each printed gain set (every level's column) under three readings of "x % disturbance
  in the input torque": the step (jaxctrl's default), the step fed forward by the law as (2.1)
  / (2.4) print it (`disturbance_feedforward=True`), and a disturbance proportional to the
  law's torque (`disturbance_form="proportional"`). Reported: J = ISTE beside the printed J,
  and the spread of J over the levels at the 10 % gains (max / min).
- `readings.ch45_printed`: Ch 4-5's printed MSE (~1e-15), TV (~2-5) and 2-norm (~ gravity's).
  NNBSMC and NNAOBSMC at their defaults on `otdirm_ch4` under: the stated set-up; friction
  off; no disturbance; the printed model (4.58) (`otdirm_published`); the printed model with
  neither. Each run is measured by the MSE over every sample (4.59), over the last 20 % of the
  samples (a tail window) and at the final time, and by TV and the 2-norm. A reading reaches a
  printed value when it lies within a decade of it.
"""

from __future__ import annotations

import numpy as np

from .items import Item, jsonable
from .tables import tables as thesis_tables

CH3_TABLES = {"smc": "3.4.3", "smcb": "3.4.4", "pidsmcb": "3.4.5"}
LEVELS = {5.0: "5%dis", 7.5: "7.5%dis", 10.0: "10%dis"}
CH3_READINGS = {"step (jaxctrl)": {}, "step fed forward (2.1)/(2.4)": dict(disturbance_feedforward=True),
                "proportional to tau": dict(disturbance_form="proportional")}
_LABELS = {"K": "K_w", "K_w": "K_w", "λ": "lam", "ϕ": "phi"}


def printed_column_gains(controller: str, table: dict, column: str, base: dict) -> dict:
    """The gains of one printed column (a level) as `controllers.make` keywords, the rest
    from `base` (the printed 10 % set); PID rows K_{p1}, K_{p2} become the vector Kp."""
    j = table["columns"].index(column)
    gains = {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in base.items()}
    for row in table["rows"]:
        label, value = row["label"], row["values"][j]
        if label.lower().startswith("objective"):
            continue
        if label in _LABELS:
            gains[_LABELS[label]] = value
        elif label.startswith("K_{") and label[3] in "pid":  # K_{p1}: Kp of joint 1
            gains["K" + label[3]][int(label[4]) - 1] = value
    return gains


def _ch3_run(mode, out):
    import jax.numpy as jnp

    from .. import controllers, metrics, plants, scenarios
    from ..simulate import simulate

    tables = thesis_tables()
    base_plant = plants.make("two_link")
    rows = []
    for controller, tid in CH3_TABLES.items():
        table = tables[tid]
        base = controllers.defaults(controller, base_plant, "thesis")
        printed_j = dict(zip(table["columns"], next(
            r["values"] for r in table["rows"] if r["label"].lower().startswith("objective"))))
        for reading, overrides in CH3_READINGS.items():
            for gains_level, column in LEVELS.items():
                gains = printed_column_gains(controller, table, column, base)
                for level in LEVELS if gains_level == 10.0 else (gains_level,):
                    scn = scenarios.make("two_link_ch3", t1=mode.study_t1, disturbance_percent=level,
                                         **overrides)
                    traj = simulate(scn, controllers.make(controller, scn.plant, **gains))
                    j = float(jnp.sum(metrics.iste(traj.ts, traj.error)))
                    rows.append(dict(controller=controller, table=tid, reading=reading,
                                     gains_of=gains_level, level=level, status=int(traj.status),
                                     J=j if int(traj.status) == 0 else None,
                                     printed_J=printed_j[LEVELS[level]]
                                     if level == gains_level else None))
    return jsonable({"rows": rows, "t1": mode.study_t1})


def spread(rows, controller, reading) -> float:
    """max / min of J over the levels at the 10 % gains (1: level-independent)."""
    js = [r["J"] for r in rows if r["controller"] == controller and r["reading"] == reading
          and r["gains_of"] == 10.0]
    return float(max(js) / min(js)) if js and all(j is not None and j > 0 for j in js) else float("nan")


def decades_from_printed(rows, controller, reading) -> float:
    """The median |log10(J / printed J)| over the levels at their own printed gains."""
    d = [abs(np.log10(r["J"] / r["printed_J"])) for r in rows
         if r["controller"] == controller and r["reading"] == reading and r["level"] == r["gains_of"]
         and r["J"] is not None and r["J"] > 0]
    return float(np.median(d)) if d else float("nan")


def _ch3_format(result, mode):
    rows = result["rows"]
    lines = [f"`two_link_ch3` over 0..{result['t1']:g} s, J = ISTE, each level's printed gains "
             "at its own level; the spread is max / min J over 5, 7.5 and 10 % at the 10 % gains "
             "(the printed J spreads over their printed levels in the last column).", "",
             "| law (table) | reading | J at 5 / 7.5 / 10 % (own gains) | printed J | decades "
             "from the printed J (median) | spread at the 10 % gains | printed spread |",
             "|---|---|---|---|---|---|---|"]
    for controller, tid in CH3_TABLES.items():
        own = [r for r in rows if r["controller"] == controller and r["level"] == r["gains_of"]]
        printed = [r["printed_J"] for r in own if r["reading"] == next(iter(CH3_READINGS))]
        for reading in CH3_READINGS:
            js = [r["J"] for r in own if r["reading"] == reading]
            lines.append(f"| {controller} ({tid}) | {reading} | "
                         + " / ".join("-" if j is None else f"{j:.3g}" for j in js)
                         + " | " + " / ".join(f"{j:.3g}" for j in printed)
                         + f" | {decades_from_printed(rows, controller, reading):.2g}"
                         + f" | {spread(rows, controller, reading):.3g} | "
                         f"{max(printed) / min(printed):.3g} |")
    return "\n".join(lines)


CH3_DISTURBANCE = Item("readings.ch3_disturbance", 3, "Ch 3's level-independent J under three "
                       "readings of the disturbance", (), _ch3_run, _ch3_format, (11.0, 20.0))


# --- Ch 4-5: which reading, if any, reaches the printed magnitudes ---------------------------
CH45_LAWS = {"nnbsmc": "NNBSMC", "nnaobsmc": "NNAOBSMC"}
CH45_READINGS = {"stated": {}, "friction off": dict(friction=False),
                 "no disturbance": dict(disturbance=None),
                 "otdirm_published": dict(plant="otdirm_published"),
                 "otdirm_published, no friction, no disturbance":
                     dict(plant="otdirm_published", friction=False, disturbance=None)}
MEASURES = ("mse_all", "mse_tail", "mse_final", "tv", "norm")


def measures(traj) -> dict:
    """Per link: the MSE over all samples, the last 20 % and the final one, TV, 2-norm."""
    from .. import metrics

    e, tau = np.asarray(traj.error), np.asarray(traj.tau)
    return dict(mse_all=np.asarray(metrics.mse(traj.ts, e)),
                mse_tail=np.asarray(metrics.tail_rms(traj.ts, e)) ** 2,
                mse_final=e[-1] ** 2, tv=np.asarray(metrics.total_variation(traj.ts, tau)),
                norm=np.asarray(metrics.input_2norm(traj.ts, tau)))


def _printed_ch45():
    """{law column: {measure: (3,) printed}} of Tables 4.8.2-4.8.4."""
    tables = thesis_tables()
    out = {}
    for tid, measure in (("4.8.2", "mse"), ("4.8.3", "tv"), ("4.8.4", "norm")):
        table = tables[tid]
        for j, column in enumerate(table["columns"]):
            out.setdefault(column, {})[measure] = [r["values"][j] for r in table["rows"]]
    return out


def reaches(ours, printed) -> bool:
    """Within a decade of the printed value on every link."""
    ours, printed = np.asarray(ours, float), np.asarray(printed, float)
    return bool(np.all(np.isfinite(ours)) and np.all(ours > 0)
                and np.all(np.abs(np.log10(ours / printed)) <= 1.0))


def _ch45_run(mode, out):
    from .. import controllers, scenarios
    from ..simulate import simulate

    printed = _printed_ch45()
    rows = []
    for law, column in CH45_LAWS.items():
        for reading, overrides in CH45_READINGS.items():
            scn = scenarios.make("otdirm_ch4", t1=mode.compare_t1, dt=mode.compare_dt, **overrides)
            traj = simulate(scn, controllers.make(law, scn.plant))
            ok = int(traj.status) == 0
            got = measures(traj) if ok else {m: [float("nan")] * 3 for m in MEASURES}
            reached = {m: ok and reaches(got[m], printed[column]["mse" if m.startswith("mse") else m])
                       for m in MEASURES}
            rows.append(dict(law=law, reading=reading, status=int(traj.status), **got,
                             reaches=reached))
    return jsonable({"rows": rows, "printed": printed, "t1": mode.compare_t1})


def _ch45_format(result, mode):
    printed = result["printed"]
    fmt = lambda v: ", ".join(f"{x:.2g}" for x in v)  # noqa: E731
    lines = [f"`otdirm_ch4` over 0..{result['t1']:g} s at the defaults; a reading reaches a printed "
             "value (Tables 4.8.2-4.8.4) within a decade on every link (marked *).", "",
             "| law | reading | MSE all samples | MSE last 20 % | MSE final | TV | 2-norm |",
             "|---|---|---|---|---|---|---|"]
    for law, column in CH45_LAWS.items():
        p = printed[column]
        lines.append(f"| {law} | **printed** | {fmt(p['mse'])} | | | {fmt(p['tv'])} | {fmt(p['norm'])} |")
        for r in (r for r in result["rows"] if r["law"] == law):
            cells = [fmt(r[m]) + (" *" if r["reaches"][m] else "") for m in MEASURES]
            lines.append(f"| {law} | {r['reading']} | " + " | ".join(cells) + " |")
    found = sorted({(r["reading"], m) for r in result["rows"] for m in MEASURES if r["reaches"][m]})
    lines += ["", "Readings that reach a printed measure: "
              + ("; ".join(f"{m} under {reading}" for reading, m in found) if found else "none") + "."]
    return "\n".join(lines)


CH45_PRINTED = Item("readings.ch45_printed", 4, "Ch 4-5's printed MSE, TV and 2-norm under other "
                    "readings of the set-up and of the MSE", (), _ch45_run, _ch45_format, (24.0, 130.0))
