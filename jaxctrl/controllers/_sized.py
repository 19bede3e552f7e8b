"""Default gains sized to an arm that the thesis never tuned (an arm from its URDF).

The sliding-mode laws reject a matched disturbance d when their corrective gain dominates it,
the reaching condition of (2.16)-(2.18): with K = K_w D(q), s_dot = -K_w f(s / phi) - D^-1 d, so
K_w > |D^-1 d|_i for every joint i. An arm's effort limits u bound what a disturbance can be
worth; `scenarios.make("joint_tracking")` steps d = 10 % of u. So on an arm that carries
`effort_accelerations` (|D(q_c)^-1 u| per joint at the middle of its ranges, `plants.from_urdf`)
the "default" gain set raises the generic K_w to

    K_w = MARGIN * STEP_FRACTION * max_i |D(q_c)^-1 u|_i     (times K_d for PIDSMCB, whose
                                                              corrective term is D K_d^-1 K_w f)

and the boundary layer phi to K_w / (LAYER_RATE * 1 ms / dt), so that the layer's rate K_w / phi
stays one the step dt of joint_tracking resolves: 1000 /s at 1 ms (2000 /s already makes RK4's
closed loop oscillate on the Panda), and in proportion on an arm whose joint damping takes a
finer step (`step_size.friction_step`: the xArm7's 1e-4 s gives 1e4 /s, which cuts the layer's
offset below, and the error it leaves, tenfold).

Inside the layer the step still leaves s = phi atanh(|D^-1 d| / K_w), about phi / 2 on the
joint the step pushes hardest, and on a surface s = ed + lambda e that is an error of s / lambda:
with the generic lambda = 10 /s, 0.07 rad on the Panda and 1 rad on the UR10. So the laws whose
surface has a linear slope (`rates`: SMC, SMCB, BSMC, IBSMC, BTSMC, IBTSMC, PIDSMCB) raise it to
SURFACE_RATE, a quarter of the layer's rate at 1 ms (the surface's pole at 250 /s, the layer's
at 1000 /s or more, both resolved by the step), and their integral gains to
SURFACE_RATE * INTEGRAL_RATE (the integral's zero at about 10 /s), in units of K_d for PIDSMCB:
the step then leaves mm or less. TSMC's nonsingular surface s = e + sig(ed)^a / lambda is itself
an error, so its layer is divided by lambda instead (`error_layer`), and lambda goes from the
generic 10 to TERMINAL_SLOPE = 100 (the thesis prints 200 on the OTDIRM): with 10 the step left
0.07 rad on the Panda and 1.1 rad on the UR10, with 100 a tenth of that, at 1.3-3.3 times the
torque's total variation (Panda, UR3, UR10, Kinova, Z1); 250 chatters (TV 1e5 and more).
The neural variants keep the generic surface and the 1 ms layer rate: their networks learn the
step, and a thinner layer or a steeper surface measured worse tail errors on them
(`layer_per_step=False`). Their k1 s term is a velocity feedback not scaled by D, whose mode
runs at k1 lambda_max(D^-1): with the generic k1 = 2.5, 4950 /s on the UR10's last wrist
(5e-4 kg m^2), which RK4 at 1 ms cannot resolve (the torque then sits at its limits, 0.5 rad
off; the observer variants diverged). So k1 is lowered to keep that rate at the layer's,
LAYER_RATE * 1 ms / dt (`damping_gain`), on the arms that need it (UR3, UR10, Kinova, Z1,
xArm7, SO-100/101; the Panda and the UR5 keep 2.5). That departs from the theorems' k1 > 2
(4.3.1 and its twins), a bound in the thesis's units, which a 1 ms step cannot honour on such
a joint.

The observer variants see the step through their NNAO, whose estimate is off by about
D^-1 d / Lambda2 (Lambda2 = Lambda1 Lambda3) until its network learns the step: with the
generic Lambda1 = Lambda3 = 200, 0.25 rad on the UR10's wrist and 0.012 on the Panda. On a
sized arm both go to OBSERVER_RATE (a double pole at 1000 /s; the filter omega_f stays at
2000 /s): UR10 0.010, Panda 0.0022, Z1 0.215 -> 0.011, Kinova 0.054 -> 0.014 rad, at about
twice the torque's total variation (2000 /s on the Z1's 5e-4 s step, with the filter at
4000 /s, measured 0.90 rad: the rate does not follow the step).

The computed-torque laws have no corrective gain: PD leaves e = D^-1 d / K_p, PID none in the
end. Where the step's accelerations outgrow the generic sliding-mode K_w (`UNSIZED_REACH`), PD's
error dynamics get a double pole at SURFACE_RATE (K_p = r^2, K_d = 2 r) and PID's a third at
INTEGRAL_RATE (K_d = 2 r + i, K_p = r^2 + 2 r i, K_i = r^2 i).

Generic gains ("generic") stay as documented; printed or tuned gains are never changed.
"""

from __future__ import annotations

import numpy as np

from ..step_size import friction_step, inverse_inertia

STEP_FRACTION = 0.1  # the joint_tracking step, a fraction of each effort limit
MARGIN = 2.0  # K_w over the step's largest joint acceleration
LAYER_RATE = 1000.0  # 1/s: K_w / phi at the 1 ms step
LAYER_STEP = 1e-3  # s: the step LAYER_RATE is for
SURFACE_RATE = 250.0  # 1/s: the slope lambda of a linear surface
TERMINAL_SLOPE = 100.0  # TSMC's lambda of s = e + sig(ed)^a / lambda (the thesis prints 200)
INTEGRAL_RATE = 10.0  # 1/s: an integral gain over the slope

OBSERVER_RATE = 1000.0  # 1/s: the NNAO's double pole Lambda1 = Lambda3 on a sized arm
UNSIZED_REACH = 50.0  # 1/s^2: the generic K_w; a step that needs less leaves the generic gains

# what a law's sized gains are, in units of K_d where the law has K_d and K_w (PIDSMCB)
SLOPE = SURFACE_RATE
INTEGRAL = SURFACE_RATE * INTEGRAL_RATE
_r, _i = SURFACE_RATE, INTEGRAL_RATE
PD_GAINS = dict(Kp=_r ** 2, Kd=2.0 * _r)
PID_GAINS = dict(Kp=_r ** 2 + 2.0 * _r * _i, Ki=_r ** 2 * _i, Kd=2.0 * _r + _i)


def layer_rate(plant) -> float:
    """K_w / phi of a sized law on `plant`: LAYER_RATE times LAYER_STEP / dt, dt the step that
    `joint_tracking` takes on the arm (`step_size.friction_step`)."""
    return LAYER_RATE * LAYER_STEP / friction_step(plant, default=LAYER_STEP)


def damping_gain(plant, gain: float, rate: float) -> float:
    """`gain`, or less where the mode of the velocity feedback `gain` s, whose rate is
    gain * lambda_max(D(q_c)^-1), would outrun `rate` (module doc)."""
    inverse = inverse_inertia(plant)
    if not np.isfinite(inverse) or inverse <= 0:
        return gain
    return min(gain, rate / inverse)


def sized_to_arm(gains: dict, plant, rates: dict | None = None, error_layer: str | None = None,
                 layer_per_step: bool = True, size_observer: bool = True) -> dict:
    """`gains` sized to `plant`'s effort limits (module doc) where the plant carries
    `effort_accelerations`: K_w and phi where the law has them, the gains `rates` (name ->
    value, times K_d where the law has K_d and K_w), and the neural laws' damping k1; else
    `gains` unchanged. `error_layer`: the gain phi is divided by, for a surface that is an
    error rather than a rate. `layer_per_step`: the layer's rate follows the arm's step
    (`layer_rate`). `size_observer`: the NNAO's Lambda1 = Lambda3 go to OBSERVER_RATE (not where
    Lambda3 is the printed law's linear gain, `law_form="printed"`)."""
    accelerations = getattr(plant, "effort_accelerations", None)
    if accelerations is None:
        return gains
    sized, step_rate = dict(gains), layer_rate(plant)
    if "k1" in gains:
        sized["k1"] = damping_gain(plant, float(np.max(gains["k1"])), step_rate)
    reach = MARGIN * STEP_FRACTION * max(accelerations)
    if size_observer and "Lambda1" in gains and "Lambda3" in gains and reach > UNSIZED_REACH:
        for name in ("Lambda1", "Lambda3"):
            sized[name] = max(float(np.max(gains[name])), OBSERVER_RATE)
    if "K_w" in gains and "phi" in gains:
        scale = float(np.max(gains["Kd"])) if "Kd" in gains else 1.0
        K_w = reach * scale
        if K_w <= float(np.max(gains["K_w"])):
            return sized
    elif rates and reach > UNSIZED_REACH:
        scale, K_w = 1.0, None
    else:
        return sized
    for name, value in (rates or {}).items():
        sized[name] = max(float(np.max(gains[name])), value * scale)
    if K_w is not None:
        divisor = float(np.max(sized[error_layer])) if error_layer else 1.0
        layer = K_w / (step_rate if layer_per_step else LAYER_RATE) / divisor
        sized.update(K_w=K_w, phi=layer)
    return sized
