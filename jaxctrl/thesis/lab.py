"""§4.8.2's laboratory arm as an experiment to run before building one: BSMC on `two_link_lab`
with the digital implementation's effects one at a time and together, and NNAOBSMC (the law
the rig was built to demonstrate) at the printed gains lam1 = 6.5042, K_w = 1, phi = 0.322
(its defaults there), beside the thesis's simulated (1.5968e-8, 6.894e-9) and experimental
(1.2e-4, 1.4e-3) MSE.

The thesis's rig: an Arduino DUE driving two RMCS-220X servos whose encoders resolve 0.2 deg
and whose output turns at most 10 RPM (1.05 rad/s); the loop rate, the torque limit and the
sensor noise are not stated. `EFFECTS` are the choices made here (a 500 Hz loop; 0.2 deg
counts; 1e-4 rad position noise; a 5 N m limit; the 10 RPM speed limit). The torque limit
alone is the actuators' saturation on the continuous loop (`jaxctrl.saturation`); with the
digital effects, the sampled loop clips its held torque (`jaxctrl.digital`).
"""

from __future__ import annotations

import numpy as np

from .. import controllers, metrics, scenarios
from ..digital import RMCS_220X_RESOLUTION
from ..simulate import simulate
from ..speed_limit import RPM

THESIS_SIMULATED_MSE = (1.5968e-8, 6.894e-9)
THESIS_EXPERIMENTAL_MSE = (1.2e-4, 1.4e-3)
EFFECTS = {
    "continuous (the model alone)": {},
    "500 Hz sampling, zero-order hold": dict(sample_rate=500.0),
    "0.2 deg encoder quantisation": dict(quantisation=float(RMCS_220X_RESOLUTION)),
    "1e-4 rad position noise": dict(noise=1e-4),
    "5 N m torque limit": dict(torque_limit=5.0),
    "sampling + quantisation + noise": dict(sample_rate=500.0,
                                            quantisation=float(RMCS_220X_RESOLUTION), noise=1e-4),
    "10 RPM servo speed limit": dict(speed_limit=10 * RPM),
    "all four": dict(sample_rate=500.0, quantisation=float(RMCS_220X_RESOLUTION), noise=1e-4,
                     torque_limit=5.0),
    "all four + 10 RPM": dict(sample_rate=500.0, quantisation=float(RMCS_220X_RESOLUTION),
                              noise=1e-4, torque_limit=5.0, speed_limit=10 * RPM),
}
# (controller, gain set, effects): BSMC under every effect, NNAOBSMC under the speed limit
LAWS = (("bsmc", "default", tuple(EFFECTS)), ("bsmc", "thesis", tuple(EFFECTS)),
        ("nnaobsmc", "default", ("continuous (the model alone)", "10 RPM servo speed limit",
                                 "all four", "all four + 10 RPM")))


def lab_experiment(t1: float = 10.0, laws=LAWS) -> list[dict]:
    """One row per (law, gain set, effect): MSE per link of q_d - q, max |tau|, max |qd|,
    status."""
    rows = []
    for controller, gains, effects in laws:
        for label in effects:
            options = EFFECTS[label]
            scn = scenarios.make("two_link_lab", t1=t1, **options)
            ctrl = controllers.make(controller, scn.plant, gains=gains)
            traj = simulate(scn, ctrl, save_every=1)
            rows.append(dict(controller=controller, gains=gains, effect=label,
                             options={k: float(v) for k, v in options.items()},
                             status=int(traj.status),
                             mse=np.asarray(metrics.mse(traj.ts, traj.error)).tolist(),
                             max_tau=np.abs(np.asarray(traj.tau)).max(axis=0).tolist(),
                             max_speed=np.abs(np.asarray(traj.qd)).max(axis=0).tolist()))
    return rows


def format_lab(rows) -> str:
    lines = ["| law | gains | effect | MSE link 1 | MSE link 2 | max abs tau [N m] | max abs qd [rad/s] |",
             "|---|---|---|---|---|---|---|",
             f"| thesis | printed | simulated (§4.8.2) | {THESIS_SIMULATED_MSE[0]:.4g} | "
             f"{THESIS_SIMULATED_MSE[1]:.4g} | - | - |",
             f"| thesis | printed | experimental (§4.8.2) | {THESIS_EXPERIMENTAL_MSE[0]:.4g} | "
             f"{THESIS_EXPERIMENTAL_MSE[1]:.4g} | - | - |"]
    for r in rows:
        status = "" if r["status"] == 0 else f" (status {r['status']})"
        lines.append(f"| {r.get('controller', 'bsmc')} | {r['gains']} | {r['effect']}{status} | "
                     f"{r['mse'][0]:.3g} | {r['mse'][1]:.3g} | "
                     + ", ".join(f"{v:.3g}" for v in r["max_tau"]) + " | "
                     + ", ".join(f"{v:.3g}" for v in r.get("max_speed", [])) + " |")
    return "\n".join(lines)
