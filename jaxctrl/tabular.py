"""Results as tables for the tools users already have: pandas DataFrames and CSV.

Each result kind has a `*_records` function (a list of flat dicts, no pandas needed) from which
`to_pandas` builds a DataFrame and `write_csv` a CSV file, so that the CSV a command writes
and the DataFrame a notebook gets hold the same rows. pandas is an optional extra
(`pip install "jaxctrl[pandas]"`); only the DataFrame functions need it.
"""

from __future__ import annotations

import csv
import math

import numpy as np

SIGNALS = ("q", "qd", "q_ref", "qd_ref", "tau", "tau_d")


def _pandas(owner: str):
    try:
        import pandas
    except ImportError:
        raise ImportError(f"{owner} needs pandas: pip install 'jaxctrl[pandas]' (or pandas)") from None
    return pandas


def trajectory_frame(traj, flat: bool = False):
    """A DataFrame indexed by time `t`, one column per (signal, joint): signals q, qd, q_ref,
    qd_ref, tau, tau_d and the error e = q_ref - q, joints numbered from 1 (`frame["q"][1]`).
    `flat=True` names the columns q1, q2, ... as in `jaxctrl simulate`'s trajectory.csv."""
    pd = _pandas("Trajectory.to_pandas")
    ts = np.asarray(traj.ts)
    if ts.ndim != 1:
        raise ValueError("Trajectory.to_pandas: a batch of trajectories (ts of shape "
                         f"{ts.shape}); take one first, e.g. jax.tree.map(lambda x: x[i], traj)")
    columns, data = [], []
    for name in (*SIGNALS, "e"):
        values = np.asarray(traj.error if name == "e" else getattr(traj, name))
        for j in range(values.shape[1]):
            columns.append(f"{name}{j + 1}" if flat else (name, j + 1))
            data.append(values[:, j])
    index = pd.Index(ts, name="t")
    frame = pd.DataFrame(np.column_stack(data), index=index,
                         columns=columns if flat else pd.MultiIndex.from_tuples(columns, names=["signal", "joint"]))
    return frame


def history_records(result) -> list[dict]:
    """One row per iteration of a `TuneResult`: best (running), mean (finite costs of the
    batch), n_diverged, n_evals (cumulative), wall_s (elapsed)."""
    history = result.history
    n = len(np.asarray(history["best"]))
    return [dict(iteration=i + 1, **{k: np.asarray(history[k])[i].item()
                                     for k in ("best", "mean", "n_diverged", "n_evals", "wall_s")})
            for i in range(n)]


def compare_records(result: dict) -> list[dict]:
    """One row per (controller, measure, link) of a `thesis.compare.run_comparison` result,
    jaxctrl's value beside the thesis's (NaN where the thesis has none) and its table."""
    rows = []
    for name, entry in result["controllers"].items():
        for measure in ("mse", "mse_hat", "tv", "norm2"):
            if measure not in entry:
                continue
            thesis = entry["thesis"].get("mse" if measure == "mse_hat" else measure)
            shown = thesis is not None and (measure != "mse" or "mse_hat" not in entry)
            for link, value in enumerate(entry[measure]):
                rows.append(dict(scenario=result["scenario"], controller=name, measure=measure,
                                 link=link + 1, jaxctrl=float(value),
                                 thesis=float(thesis["values"][link]) if shown else math.nan,
                                 thesis_table=thesis["table"] if shown else "",
                                 status=int(entry["status"])))
    return rows


def study_records(results: dict) -> list[dict]:
    """One row per tuning of a `thesis.study.run_study` result (the tuning tables; the
    scheduling rows and orderings stay in study.json), the gains as `gain_<name>` columns."""
    rows = []
    for table, entries in results.items():
        if table in ("orderings", "scheduling"):
            continue
        for r in entries:
            rows.append(dict(table=table, controller=r["controller"], cost=r["cost"], tuner=r["tuner"],
                             disturbance_percent=10.0 if r["percent"] is None else float(r["percent"]),
                             J_jaxctrl=float(r["best_cost"]),
                             J_thesis=math.nan if r["thesis_j"] is None else float(r["thesis_j"]),
                             thesis_table=r["thesis_table"],
                             **{f"gain_{k}": float(v) for k, v in r["best_params"].items()}))
    return rows


def to_pandas(records: list[dict], owner: str = "jaxctrl.tabular.to_pandas"):
    """A DataFrame of `records` (columns in first-seen order)."""
    pd = _pandas(owner)
    columns = list(dict.fromkeys(k for r in records for k in r))
    return pd.DataFrame.from_records(records, columns=columns)


def write_csv(records: list[dict], path) -> None:
    """`records` as a CSV file (the columns of `to_pandas`; empty cells where a row lacks one)."""
    columns = list(dict.fromkeys(k for r in records for k in r))
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows(records)
