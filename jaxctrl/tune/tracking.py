"""How well a tuned law tracks: the tail RMS error per joint and the peak torque at theta.

A cost such as ISTE ranks gains; a control engineer also asks whether the best one tracks.
`tracking(objective, theta)` re-runs theta on the objective's first scenario and reports

    tail_rms[i] = sqrt(mean over the last 20 % of the horizon of e_i(t)^2)    (rad, m)
    peak_torque[i] = max_t |tau_i(t)|

with `tracks` = every tail_rms below `TRACKS` (1e-2, also the threshold of `thesis.defaults`).
"""

from __future__ import annotations

import jax
import numpy as np

from .. import metrics

TRACKS = 1e-2
TAIL = 0.2


def trajectory_tracking(traj) -> dict:
    """{"tail_rms", "peak_torque", "tracks"} of a Trajectory (module doc); inf where the
    rollout failed."""
    e, tau = np.asarray(traj.error), np.asarray(traj.tau)
    if int(traj.status) != 0 or not (np.all(np.isfinite(e)) and np.all(np.isfinite(tau))):
        inf = [float("inf")] * e.shape[1]
        return dict(tail_rms=inf, peak_torque=inf, tracks=False)
    rms = np.asarray(metrics.tail_rms(traj.ts, e, TAIL))
    return dict(tail_rms=rms.tolist(), peak_torque=np.abs(tau).max(axis=0).tolist(),
                tracks=bool(np.all(rms < TRACKS)))


def first_trajectory(objective, theta):
    """The rollout of theta (natural values, the order of `objective.params`) on the
    objective's first scenario, sampled as the objective samples it."""
    from ..simulate import simulate

    scenario = jax.tree_util.tree_map(lambda x: x[0], objective.scenarios)
    controller = objective.controller_for(np.asarray(theta, dtype=float))
    return simulate(scenario, controller, solver=objective.solver,
                    save_every=objective.save_every, dtype=objective.dtype)


def tracking(objective, theta) -> dict:
    """`trajectory_tracking` of theta on the objective's first scenario."""
    return trajectory_tracking(first_trajectory(objective, theta))
