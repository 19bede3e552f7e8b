"""Side-by-side comparison of controllers on a scenario with the thesis's measures.

Per link: MSE of q_d - q, and of q_d - q_hat where an observer exists (the thesis's (4.59) uses
q_hat), total variation of tau (4.95) and the 2-norm of tau, all on the saved grid (the thesis's
0..30 s at 1e-4 s by default: the 2-norm depends on it, reading 9), beside the thesis's
table values (Tables 4.5.1, 4.8.2-4.8.4, 4.12.1-3, 5.5.1-3, 5.9.1-3, 5.13.1-3). Matching the
thesis's numbers is not the aim (reading 8): its MSEs of 1e-15..1e-22 are implausible.
"""

from __future__ import annotations

import functools
import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import numpy as np

from .. import controllers, metrics, scenarios
from .._validation import check_choice
from ..controllers._registry import GAIN_SETS
from ..simulate import simulate
from .tables import thesis_values

MEASURE_LABELS = {"mse": "MSE(q_d - q)", "mse_hat": "MSE(q_d - q_hat)", "tv": "TV(tau)",
                  "norm2": "||tau||_2"}


def run_comparison(scenario_name: str, controller_names, t1=30.0, dt=1e-4, substeps=5,
                   progress=None, devices=None, gains="default", traces=False,
                   plant=None) -> dict:
    """Simulate each controller on the scenario; return measures and thesis values.

    The loop is integrated at dt / substeps and sampled every dt: the thesis's boundary layers
    (K_w / phi up to ~1e5 per s) make RK4 at 1e-4 s chatter numerically, which inflates TV and
    the 2-norm about tenfold; at 2e-5 s (substeps = 5) they have converged to about 2 %
    (1e-5 s moves TV by 1-2 %, the MSE and the 2-norm by less than 0.1 %).

    The rollouts are independent: each runs in its own thread on one of `devices` (default:
    every device JAX sees; the largest closed loops spread first), so that on a CPU split into
    several devices they compile and run side by side. (A rollout that reports progress runs
    on the thread that dispatched it, so one thread for all would run them one by one.)
    progress: a function (controller name, completed fraction), or None.
    gains: the controllers' gain set ("default", "thesis": as printed, "generic").
    traces: keep each rollout downsampled (`figures.Trace`, entry "trace") for the figures.
    plant: the scenario's plant (None: its own; an arm for "joint_tracking").
    """
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"compare: parameter 'substeps' must be an integer >= 1, got {substeps!r}")
    if not (np.isfinite(dt) and np.isfinite(t1) and 0 < dt < t1):
        raise ValueError(f"compare: parameters 'dt' and 't1' must be finite with 0 < dt < t1, got "
                         f"dt={dt!r}, t1={t1!r}")
    scn = scenarios.make(scenario_name, t1=t1, dt=dt / substeps,
                         **({} if plant is None else {"plant": plant}))
    result = {"scenario": scenario_name, "t1": t1, "dt": dt, "substeps": substeps, "controllers": {}}
    devices = list(jax.devices()) if devices is None else list(devices)
    start = time.perf_counter()
    built = {name: controllers.make(name, scn.plant, gains=gains) for name in controller_names}
    check_choice("compare", "gains", gains, GAIN_SETS)
    result["gains"] = gains

    def rollout(name, device):
        # the scenario and the controller on one device: the rollout runs there
        on_device = jax.device_put((scn, built[name]), device)
        report = None if progress is None else functools.partial(progress, name)
        traj = jax.block_until_ready(simulate(*on_device, save_every=substeps, progress=report))
        return traj, time.perf_counter() - start

    plan = _schedule(scn, built, devices)
    with ThreadPoolExecutor(max_workers=max(1, len(plan))) as pool:
        futures = {name: pool.submit(rollout, name, device) for name, device in plan}
        done = {name: futures[name].result() for name in controller_names}
    for name, (traj, wall) in done.items():
        entry = {
            "status": int(traj.status), "wall_s": wall,
            "mse": np.asarray(metrics.mse(traj.ts, traj.error)).tolist(),
            "tv": np.asarray(metrics.total_variation(traj.ts, traj.tau)).tolist(),
            "norm2": np.asarray(metrics.input_2norm(traj.ts, traj.tau)).tolist(),
            # the box plots' spread (Figs 4.28-4.30) and the error left at the end
            "tau_iqr": np.subtract(*np.percentile(np.asarray(traj.tau), [75, 25], axis=0)).tolist(),
            "tail_rms": np.asarray(metrics.tail_rms(traj.ts, traj.error)).tolist(),
            "thesis": {k: {"table": v[0], "values": v[1]} for k, v in
                       thesis_values(scenario_name, name).items()},
            "tau": np.asarray(traj.tau[:: max(1, len(traj.ts) // 5000)]),
        }
        if traces:
            from .figures import Trace

            entry["trace"] = Trace.of(traj)
        if "q_hat" in traj.outputs:
            entry["mse_hat"] = np.asarray(metrics.mse(traj.ts, traj.q_ref - traj.outputs["q_hat"])).tolist()
        result["controllers"][name] = entry
    return result


def _schedule(scenario, built: dict, devices):
    """(name, device) in dispatch order: the largest closed loops (by state entries, a proxy
    for the cost of a step) first, each on the device with the least work so far (longest
    processing time first), so that the big ones start while the others compile."""
    def size(ctrl):
        state = (scenario.plant.initial_state(scenario.q0, scenario.qd0), ctrl.init(scenario))
        return sum(int(np.size(x)) for x in jax.tree_util.tree_leaves(state))

    load = [0] * len(devices)
    order = []
    for name in sorted(built, key=lambda n: -size(built[n])):
        i = load.index(min(load))
        load[i] += size(built[name])
        order.append((name, devices[i]))
    return order


def format_table(result: dict) -> str:
    """A Markdown table: one row per (controller, measure), one column per link, thesis beside."""
    lines = [f"Scenario {result['scenario']}, 0..{result['t1']:g} s sampled at {result['dt']:g} s "
             f"(RK4 at {result['dt'] / result.get('substeps', 1):g} s)", ""]
    n = len(next(iter(result["controllers"].values()))["mse"])
    header = "| controller | measure | " + " | ".join(
        f"link {i + 1} (jaxctrl) | link {i + 1} (thesis)" for i in range(n)) + " | thesis table |"
    lines += [header, "|" + "---|" * (3 + 2 * n)]
    lines += _published_rows(result["scenario"], n)
    for name, entry in result["controllers"].items():
        for measure in ("mse", "mse_hat", "tv", "norm2"):
            if measure not in entry:
                continue
            ours = entry[measure]
            thesis_measure = "mse" if measure == "mse_hat" else measure
            thesis = entry["thesis"].get(thesis_measure)
            # the thesis's MSE is of q_hat for observer-based controllers (4.59)
            show_thesis = thesis is not None and (measure != "mse" or "mse_hat" not in entry)
            cells = []
            for i in range(n):
                cells.append(f"{ours[i]:.4g}")
                cells.append(f"{thesis['values'][i]:.4g}" if show_thesis else "-")
            table = thesis["table"] if show_thesis else "-"
            status = "" if entry["status"] == 0 else f" (status {entry['status']})"
            lines.append(f"| {name}{status} | {MEASURE_LABELS[measure]} | " + " | ".join(cells) + f" | {table} |")
    return "\n".join(lines)


def _published_rows(scenario: str, n: int):
    """The CRLSMC baseline (Tran et al. 2015) exists only as published numbers: show them."""
    from .tables import COMPARISON_TABLES, MEASURES, tables

    rows = []
    seen = set()
    for group in COMPARISON_TABLES.get(scenario, []):
        for measure, number in zip(MEASURES, group):
            if number is None or measure in seen:
                continue
            table = tables()[number]
            if "CRLSMC" in table["columns"]:
                j = table["columns"].index("CRLSMC")
                values = [row["values"][j] for row in table["rows"]][:n]
                cells = " | ".join(f"- | {v:.4g}" for v in values)
                rows.append(f"| CRLSMC (published) | {MEASURE_LABELS[measure]} | {cells} | {number} |")
                seen.add(measure)
    return rows


def torque_boxplot(result: dict, path):
    """Box plot of the control torque per link, one box per controller (Figs 4.28-4.30)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    names = list(result["controllers"])
    n = result["controllers"][names[0]]["tau"].shape[1]
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.6), squeeze=False)
    for i in range(n):
        ax = axes[0, i]
        ax.boxplot([result["controllers"][c]["tau"][:, i] for c in names], showfliers=False)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30)
        ax.set_title(f"link {i + 1} control torque")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(result: dict, out: Path):
    out.mkdir(parents=True, exist_ok=True)
    table = format_table(result)
    (out / "compare.md").write_text(table + "\n")
    serialisable = {**result, "controllers": {k: {kk: vv for kk, vv in v.items() if kk != "tau"}
                                              for k, v in result["controllers"].items()}}
    (out / "compare.json").write_text(json.dumps(serialisable, indent=2))
    from ..tabular import compare_records, write_csv

    write_csv(compare_records(result), out / "compare.csv")
    torque_boxplot(result, out / "torque_boxplot.png")
    return table


def to_pandas(result: dict):
    """The comparison as a DataFrame: a row per (controller, measure, link), jaxctrl beside the
    thesis (the rows of compare.csv)."""
    from ..tabular import compare_records
    from ..tabular import to_pandas as frame

    return frame(compare_records(result), "compare.to_pandas")
