"""The thesis's figure kinds, drawn from `Trace`s (downsampled rollouts):

- `overlay`: tracking, error and torque of several controllers or disturbance levels, one row
  per joint (Figs 2.3-2.8, 3.4-3.14, 4.5-4.24, 5.3-5.11);
- `mse_against_time`: the running MSE(t) = (1/t) int_0^t e^2 per joint (Figs 4.11-4.13,
  4.25-4.27, 5.12-5.14);
- `torque_boxplot`: notched box plots of the torque per joint with means and outliers
  (Figs 4.28-4.30, 5.15-5.17);
- `convergence`: the tuners' best cost against evaluations and wall-clock time;
- `anova_boxes`: side-by-side box plots of log10 J per approach over the test levels (Fig 3.15);
- `observer_errors`: the NN observer's estimation errors |q~| and |p~| against time (4.92)-(4.93).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

MAX_POINTS = 3000  # samples kept per trace: enough for the figures, small on disk
EXTRA = "jaxctrl extra (no thesis figure)"  # the label of a figure the thesis does not have


@functools.cache
def _figure_list() -> tuple:
    import json
    from pathlib import Path

    return tuple(json.loads((Path(__file__).with_name("thesis_figures.json")).read_text(encoding="utf-8")).items())


def thesis_figures() -> dict:
    """{"4.25": "MSE of link 1", ...}: the thesis's list of figures (number: caption); read
    once, a fresh dict each call."""
    return dict(_figure_list())


def figure_numbers(label: str) -> list[str]:
    """The thesis figures a label names: "Fig 2.15" -> ["2.15"], "Figs 4.16-4.24" -> 4.16 ..
    4.24 (one chapter); [] for `EXTRA`. A label of any other form is refused."""
    import re

    if label.startswith(EXTRA):
        return []
    m = re.fullmatch(r"Figs? (\d+)\.(\d+)(?:-(\d+)\.(\d+))?", label)
    if m is None:
        raise ValueError(f"figure label {label!r}: expected 'Fig C.N', 'Figs C.N-C.M' or {EXTRA!r}")
    chapter, first, end_chapter, last = m.groups()
    if last is None:
        return [f"{chapter}.{first}"]
    if end_chapter != chapter or int(last) < int(first):
        raise ValueError(f"figure label {label!r}: a range within one chapter, in order")
    return [f"{chapter}.{k}" for k in range(int(first), int(last) + 1)]


@dataclasses.dataclass
class Trace:
    """One rollout, downsampled: ts (T,), q, q_ref, tau (T, n), q_hat (T, n) or None."""

    ts: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    q_hat: np.ndarray | None = None

    @classmethod
    def of(cls, traj, max_points: int = MAX_POINTS) -> "Trace":
        step = max(1, len(traj.ts) // max_points)
        q_hat = traj.outputs.get("q_hat") if hasattr(traj, "outputs") else None
        return cls(ts=np.asarray(traj.ts)[::step], q=np.asarray(traj.q)[::step],
                   q_ref=np.asarray(traj.q_ref)[::step], tau=np.asarray(traj.tau)[::step],
                   q_hat=None if q_hat is None else np.asarray(q_hat)[::step])

    @property
    def error(self):
        return self.q_ref - self.q

    def arrays(self, prefix: str) -> dict:
        out = {f"{prefix}/{k}": v for k, v in dataclasses.asdict(self).items() if v is not None}
        return out

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> "Trace":
        get = lambda k: arrays[f"{prefix}/{k}"] if f"{prefix}/{k}" in arrays else None  # noqa: E731
        return cls(ts=get("ts"), q=get("q"), q_ref=get("q_ref"), tau=get("tau"), q_hat=get("q_hat"))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def overlay(traces: dict, path, title: str = ""):
    """Rows per joint; columns: q (reference dashed), error q_ref - q, torque."""
    plt = _pyplot()
    first = next(iter(traces.values()))
    n = first.q.shape[1]
    fig, axes = plt.subplots(n, 3, figsize=(13, 2.5 * n + 0.6), squeeze=False, sharex=True)
    for i in range(n):
        ax_q, ax_e, ax_t = axes[i]
        ax_q.plot(first.ts, first.q_ref[:, i], "k--", lw=1.3, label="reference")
        for label, tr in traces.items():
            ax_q.plot(tr.ts, tr.q[:, i], lw=1.0, label=label)
            ax_e.plot(tr.ts, tr.error[:, i], lw=1.0, label=label)
            ax_t.plot(tr.ts, tr.tau[:, i], lw=0.8, label=label)
        ax_q.set_ylabel(f"joint {i + 1}")
        for ax in axes[i]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("tracking q")
    axes[0, 1].set_title("error q_ref - q")
    axes[0, 2].set_title("control torque")
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def running_mse(ts, e):
    """(1/t) int_0^t e^2 dt per column (trapezoid), 0 at t = 0."""
    ts, e2 = np.asarray(ts), np.asarray(e) ** 2
    dt = np.diff(ts)[:, None]
    integral = np.concatenate([np.zeros((1, e2.shape[1])),
                               np.cumsum(0.5 * (e2[1:] + e2[:-1]) * dt, axis=0)])
    with np.errstate(invalid="ignore", divide="ignore"):
        out = integral / (ts - ts[0])[:, None]
    out[0] = 0.0
    return out


def mse_against_time(traces: dict, path, title: str = ""):
    """Running MSE per joint, one curve per controller (log scale)."""
    plt = _pyplot()
    n = next(iter(traces.values())).q.shape[1]
    fig, axes = plt.subplots(1, n, figsize=(4.3 * n, 3.4), squeeze=False)
    for i in range(n):
        ax = axes[0, i]
        for label, tr in traces.items():
            ax.plot(tr.ts[1:], running_mse(tr.ts, tr.error)[1:, i], lw=1.1, label=label)
        ax.set_yscale("log")
        ax.set_title(f"link {i + 1}: MSE(t)")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def torque_boxplot(traces: dict, path, title: str = ""):
    """Notched box plots of the torque per joint, means (triangles) and outliers shown."""
    plt = _pyplot()
    names = list(traces)
    n = traces[names[0]].tau.shape[1]
    fig, axes = plt.subplots(1, n, figsize=(4.3 * n, 3.8), squeeze=False)
    for i in range(n):
        ax = axes[0, i]
        ax.boxplot([traces[c].tau[:, i] for c in names], notch=True, showmeans=True,
                   showfliers=True, flierprops=dict(markersize=2, alpha=0.4))
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, fontsize=8)
        ax.set_title(f"link {i + 1} control torque")
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def convergence(histories: dict, path, title: str = ""):
    """Best cost against evaluations and wall-clock time; histories {tuner: history dict with
    'n_evals', 'best', 'wall_s'} (`TuneResult.history`)."""
    plt = _pyplot()
    fig, (ax_e, ax_t) = plt.subplots(1, 2, figsize=(10, 4))
    for name, h in histories.items():
        best = np.asarray(h["best"], dtype=float)
        ax_e.plot(h["n_evals"], best, label=name)
        ax_t.plot(np.asarray(h["wall_s"]), best, label=name)
    for ax, xlabel in ((ax_e, "objective evaluations"),
                       (ax_t, "wall-clock time [s] (compilation excluded)")):
        ax.set_xlabel(xlabel)
        ax.set_ylabel("best cost")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def observer_errors(errors: dict, path, title: str = ""):
    """|q~| and |p~| per joint against time, one colour per law (log scale); errors
    {label: (ts, q_tilde (T, n), p_tilde (T, n))}."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    lows = [[], []]
    for k, (label, (ts, q_tilde, p_tilde)) in enumerate(errors.items()):
        colour = f"C{k}"
        for j in range(q_tilde.shape[1]):
            style = dict(color=colour, lw=0.9, ls=("-", "--", ":")[j % 3],
                         label=f"{label} joint {j + 1}")
            for a, x in enumerate((q_tilde[1:, j], p_tilde[1:, j])):  # both start at 0
                axes[a].plot(ts[1:], np.abs(x), **style)
                lows[a].append(np.percentile(np.abs(x), 1))
    for ax, low, name in zip(axes, lows, ("|q~| = |q - q_hat| [rad]", "|p~| = |qd - p_hat| [rad/s]")):
        ax.set_yscale("log")
        if low:  # the dips through zero would stretch the axis to 1e-16
            ax.set_ylim(bottom=max(1e-12, 0.3 * min(low)))
        ax.set_xlabel("t [s]")
        ax.set_title(name)
        ax.grid(alpha=0.3, which="both")
    axes[1].legend(fontsize=6, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def anova_boxes(panels: dict, path, title: str = ""):
    """Side-by-side box plots of log10 J, one box per approach and one panel per data set
    (Fig 3.15's anova1 plots); panels {panel title: {approach: J values over the levels}}."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.3 * len(panels), 3.8), squeeze=False)
    for ax, (name, groups) in zip(axes[0], panels.items()):
        labels = list(groups)
        ax.boxplot([np.log10(np.asarray(groups[k], dtype=float)) for k in labels], showmeans=True)
        ax.set_xticks(range(1, len(labels) + 1), labels)
        ax.set_ylabel("log10 J")
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
