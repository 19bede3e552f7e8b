"""Default corrective gains sized to an arm that the thesis never tuned (an arm from its URDF).

The sliding-mode laws reject a matched disturbance d when their corrective gain dominates it,
the reaching condition of (2.16)-(2.18): with K = K_w D(q), s_dot = -K_w f(s / phi) - D^-1 d, so
K_w > |D^-1 d|_i for every joint i. An arm's effort limits u bound what a disturbance can be
worth; `scenarios.make("joint_tracking")` steps d = 10 % of u. So on an arm that carries
`effort_accelerations` (|D(q_c)^-1 u| per joint at the middle of its ranges, `plants.from_urdf`)
the "default" gain set raises the generic K_w to

    K_w = MARGIN * STEP_FRACTION * max_i |D(q_c)^-1 u|_i     (times K_d for PIDSMCB, whose
                                                              corrective term is D K_d^-1 K_w f)

and the boundary layer phi to K_w / LAYER_RATE, so that the layer's rate K_w / phi stays one the
1 ms step of joint_tracking resolves (2000 /s already makes RK4's closed loop oscillate on the
Panda). Generic gains ("generic") stay as documented; printed or tuned gains are never changed.
"""

from __future__ import annotations

import numpy as np

STEP_FRACTION = 0.1  # the joint_tracking step, a fraction of each effort limit
MARGIN = 2.0  # K_w over the step's largest joint acceleration
LAYER_RATE = 1000.0  # 1/s: K_w / phi


def sized_to_arm(gains: dict, plant) -> dict:
    """`gains` with K_w and phi sized to `plant`'s effort limits (module doc), where the plant
    carries `effort_accelerations` and the law has both gains; else `gains` unchanged."""
    accelerations = getattr(plant, "effort_accelerations", None)
    if accelerations is None or "K_w" not in gains or "phi" not in gains:
        return gains
    scale = float(np.max(gains["Kd"])) if "Kd" in gains else 1.0
    K_w = MARGIN * STEP_FRACTION * max(accelerations) * scale
    if K_w <= float(np.max(gains["K_w"])):
        return gains
    return {**gains, "K_w": K_w, "phi": max(float(np.max(gains["phi"])), K_w / LAYER_RATE)}
