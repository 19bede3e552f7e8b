"""Figures: tracking, tracking error and control torque per joint."""

from __future__ import annotations

import numpy as np


def plot_trajectory(traj, path=None, title: str | None = None):
    """One row per joint: q and q_ref, the error q_ref - q, and tau. Saves to `path` if given.

    Returns the matplotlib Figure.
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ts = np.asarray(traj.ts)
    q, q_ref, tau = np.asarray(traj.q), np.asarray(traj.q_ref), np.asarray(traj.tau)
    n = q.shape[1]
    fig, axes = plt.subplots(n, 3, figsize=(12, 2.6 * n), squeeze=False, sharex=True)
    for i in range(n):
        ax_q, ax_e, ax_t = axes[i]
        ax_q.plot(ts, q_ref[:, i], "k--", lw=1.2, label="q_ref")
        ax_q.plot(ts, q[:, i], lw=1.2, label="q")
        ax_q.set_ylabel(f"joint {i + 1}")
        ax_e.plot(ts, q_ref[:, i] - q[:, i], lw=1.0, color="tab:red")
        ax_t.plot(ts, tau[:, i], lw=1.0, color="tab:green")
        for ax in (ax_q, ax_e, ax_t):
            ax.grid(alpha=0.3)
    axes[0, 0].set_title("tracking")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 1].set_title("error q_ref - q")
    axes[0, 2].set_title("control torque tau")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
