"""The thesis's experiment set-ups by name: `names()` and `make(name, **overrides)`.

A `Scenario` bundles plant, reference, disturbance, initial state and time grid. The thesis
simulates 0..30 s at 1e-4 s; the defaults here are shorter (documented per scenario) so a run
takes seconds; `make(name, t1=30.0, dt=1e-4)` gives the thesis's grid.

| name             | plant               | reference              | disturbance                    | q0, qd0                   | t1, dt     |
|------------------|---------------------|------------------------|--------------------------------|---------------------------|------------|
| single_link_ch2  | single_link_flexible| unit step              | 10 % of 1 N m step at 1 s      | 0, 0                      | 5, 1e-3    |
| two_link_ch3     | two_link            | [sin t, cos t]         | 10 % of 8000 N m step at 1 s   | [0, 1], [1, 0]            | 5, 1e-3    |
| three_link_ch3   | three_link_planar   | §3.5 multi-sines       | 10 % of 8000 N m step at 1 s   | 0, 0                      | 5, 1e-3    |
| otdirm_ch4_smc   | otdirm (g = 9.8)    | [sin t, cos t, cos t]  | [5, .5, .5] sin 5t             | [0, 1, 1], [1, 0, 0]      | 5, 1e-4    |
| otdirm_ch4       | otdirm              | [sin t, cos t, cos t]  | [5, .5, .5] sin 5t             | [.9, .1, .1], 0           | 5, 1e-4    |
| otdirm_ch5       | otdirm              | [sin t, cos t, cos t]  | [5, .5, .5] sin 5t             | [.9, .1, .1], 0 (reading 15)| 5, 1e-4    |
| two_link_lab     | two_link_lab        | [sin t, cos t]         | [.5, .55] sin 5t               | [0, 1], [1, 0]            | 5, 1e-3    |
| joint_tracking   | any arm (`plant=`)  | sinusoids in the limits| 10 % of each effort limit at 1 s| q_d(0), qd_d(0)          | 5, 1e-3 (*)|

`joint_tracking` fits any arm (`make("joint_tracking", plant=jaxctrl.plants.robot("panda"))`):
per joint q_d = middle of the position range + a sin(t + phase), a = a quarter of the range, at
most 0.5 rad (or m) and half the velocity limit; phases alternate sin, cos; the torque is
saturated at the URDF's effort limits (`torque_limit=False`: unsaturated); the step is a
percentage of each joint's effort limit. (*) The step is 1 ms unless the arm's own joint damping
is stiff at it: then the largest of 5e-4, 2e-4, 1e-4, ... s that damps it
(`jaxctrl.step_size.friction_step`: the xArm7 gets 1e-4 s, the Z1 5e-4 s); `dt=` overrides.

Choices the thesis leaves open (readings 10 and 15, docs/thesis-readings.md): the single link's maximum
operating torque (1 N m here) and its unit-step reference; the 2-DOF arm's reference and initial
state (those of §4.8.2); the step disturbances start at t_step = 1 s so that their rejection is
visible; the 3-DOF arm uses the 2-DOF arm's 8000 N m maximum torque (its tables are the 2-DOF
ones). The OTDIRM scenarios keep the thesis's 1e-4 s step because the thesis's SMC gains
(K_w / phi ~ 1e4 to 1e5 per s) need it with RK4.

A digital implementation (`jaxctrl.digital`: the controller sampled with zero-order hold,
encoder quantisation, position noise, torque saturation) on any scenario, e.g. §4.8.2's
laboratory arm before it is built: `make("two_link_lab", sample_rate=1000.0,
quantisation=jaxctrl.digital.RMCS_220X_RESOLUTION, torque_limit=2.0, noise=1e-4, noise_seed=0)`
(Hz; rad per count; N m; rad standard deviation). Each is off (None) by default; the sample
period must be a whole number of steps dt. `torque_limit` alone is no digital loop but the
actuators' saturation on the continuous one (`jaxctrl.saturation`: the torque clipped at every
solver stage, any solver); `joint_tracking` saturates so at the URDF's effort limits. A servo's
speed limit, `speed_limit=` rad/s (a scalar or one per joint; the RMCS-220X's 10 RPM is
`jaxctrl.speed_limit.RPM * 10`), holds a rigid arm's joints at that speed
(`jaxctrl.speed_limit`; fixed-step rollouts only).

Overrides: `disturbance` (None or False for none, an AbstractDisturbance, or a function of t),
`disturbance_percent` (step scenarios), `friction` (False: frictionless, True: thesis default,
or a `jaxctrl.Friction`), `t1`, `dt`, `q0`, `qd0`, `plant` (a plant or a plant name),
`reference`, `plant_params` (a dict of plant parameter overrides), `speed_limit`;
two readings of Ch 2-3's disturbance: `disturbance_feedforward=True` (the computed torque
(2.1)/(2.4) as printed, with + tau_d: the law feeds the known disturbance forward) and, on the
step scenarios, `disturbance_form="proportional"` (tau_d = percent / 100 * tau after t_step,
`ProportionalDisturbance`, in place of a step of percent % of the maximum torque).
"""

from __future__ import annotations

import math
from typing import Callable, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import plants as _plants
from . import step_size as _step_size
from ._custom_types import Array
from ._validation import check_choice, check_positive, check_unknown, is_concrete
from .disturbances import (
    AbstractDisturbance,
    ProportionalDisturbance,
    SinusoidalDisturbance,
    StepDisturbance,
    as_disturbance,
)
from .references import AbstractReference, Sinusoids, Step


class Sampling(eqx.Module):
    """What a digital implementation adds to a scenario (None: that effect is absent); see
    `jaxctrl.digital` for the loop it gives."""

    sample_rate: Optional[float] = eqx.field(static=True, default=None)  # Hz; None: every step
    quantisation: Optional[Array] = None  # rad (m for prismatic joints) per encoder count
    torque_limit: Optional[Array] = None  # N m, per joint or shared
    noise: Optional[Array] = None  # standard deviation of the position noise, rad
    key: Optional[Array] = None  # the noise's PRNG key (raw, jax.random.PRNGKey)

    @property
    def saturation_only(self) -> bool:
        """True when the torque limit is the only effect: the actuator's saturation on the
        continuous loop (`jaxctrl.saturation`), not a digital loop."""
        return (self.torque_limit is not None and self.sample_rate is None
                and self.quantisation is None and self.noise is None)

    def period_steps(self, dt: float, owner: str = "scenario") -> int:
        """Steps of size dt per sample (the sample period must be a whole number of steps)."""
        if self.sample_rate is None:
            return 1
        steps = 1.0 / (self.sample_rate * dt)
        k = int(round(steps))
        if k < 1 or abs(steps - k) > 1e-6 * steps:
            raise ValueError(f"{owner}: parameter 'sample_rate' must make the sample period "
                             f"1 / sample_rate a whole number (>= 1) of steps dt = {dt:g} s, got "
                             f"sample_rate = {self.sample_rate:g} Hz ({steps:g} steps)")
        return k


class Scenario(eqx.Module):
    """One closed-loop experiment: plant, reference, disturbance, x0 and time grid."""

    plant: _plants.AbstractPlant
    reference: AbstractReference
    disturbance: AbstractDisturbance
    q0: Array
    qd0: Array
    t1: float = eqx.field(static=True)
    dt: float = eqx.field(static=True)
    t0: float = eqx.field(static=True, default=0.0)
    name: str = eqx.field(static=True, default="custom")
    max_torque: Optional[float] = eqx.field(static=True, default=None)
    sampling: Optional[Sampling] = None  # a digital controller's sampling (jaxctrl.digital)
    speed_limit: Optional[Array] = None  # rad/s per joint (jaxctrl.speed_limit)
    # (2.1)/(2.4) as printed: the law feeds the (known) disturbance forward, tau - tau_d
    disturbance_feedforward: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        n = self.plant.n_dof
        for label, value in (("q0", self.q0), ("qd0", self.qd0)):
            if tuple(jnp.shape(value)) != (n,):
                raise ValueError(
                    f"scenario {self.name!r}: parameter '{label}' must have shape ({n},) for "
                    f"plant {type(self.plant).__name__}, got {tuple(jnp.shape(value))}"
                )
        if self.reference.n_dof != n:
            raise ValueError(
                f"scenario {self.name!r}: parameter 'reference' has {self.reference.n_dof} "
                f"joints, the plant has {n}"
            )
        check_positive(f"scenario {self.name!r}", "dt", self.dt)
        if not (math.isfinite(self.t1) and self.t1 > self.t0):
            raise ValueError(
                f"scenario {self.name!r}: parameter 't1' must be finite and > t0 = {self.t0}, "
                f"got {self.t1}"
            )
        if is_concrete(self.dt) and float(self.dt) > self.t1 - self.t0:
            raise ValueError(
                f"scenario {self.name!r}: parameter 'dt' ({self.dt:g}) must not exceed the "
                f"horizon t1 - t0 = {self.t1 - self.t0:g}"
            )

    @property
    def n_dof(self) -> int:
        return self.plant.n_dof

    @property
    def n_steps(self) -> int:
        """Number of fixed steps of size dt in [t0, t1] (rounded to the nearest integer)."""
        return max(1, int(round((self.t1 - self.t0) / self.dt)))


_OTDIRM_REF = ("sin", "cos", "cos")
_OTDIRM_DIST = (5.0, 0.5, 0.5)


def _single_link_ch2():
    return dict(plant="single_link_flexible", reference=Step((1.0,)), step_percent=10.0,
                max_torque=1.0, q0=[0.0], qd0=[0.0], t1=5.0, dt=1e-3)


def _two_link_ch3():
    return dict(plant="two_link", reference=Sinusoids.sin_cos(["sin", "cos"]), step_percent=10.0,
                max_torque=8000.0, q0=[0.0, 1.0], qd0=[1.0, 0.0], t1=5.0, dt=1e-3)


def _three_link_ch3():
    pi = np.pi
    ref = Sinusoids(
        amplitudes=[[0.09, 0.03], [0.07, 0.056], [0.12, 0.09]],
        frequencies=[[pi, 14 * pi], [17 * pi, 9 * pi], [5 * pi, 2 * pi]],
    )
    return dict(plant="three_link_planar", reference=ref, step_percent=10.0, max_torque=8000.0,
                q0=[0.0, 0.0, 0.0], qd0=[0.0, 0.0, 0.0], t1=5.0, dt=1e-3)


def _otdirm(q0, qd0, **plant_params):
    return dict(plant="otdirm", plant_params=plant_params,
                reference=Sinusoids.sin_cos(_OTDIRM_REF),
                disturbance=SinusoidalDisturbance(_OTDIRM_DIST, omega=5.0),
                q0=q0, qd0=qd0, t1=5.0, dt=1e-4)


def _two_link_lab():
    return dict(plant="two_link_lab", reference=Sinusoids.sin_cos(["sin", "cos"]),
                disturbance=SinusoidalDisturbance((0.5, 0.55), omega=5.0),
                q0=[0.0, 1.0], qd0=[1.0, 0.0], t1=5.0, dt=1e-3)


def _joint_tracking(plant=None):
    """Any arm within its limits (`plants.from_urdf`): per joint a sinusoid of 1 rad/s about the
    middle of the position range, its amplitude a quarter of the range, at most 0.5 (rad or m)
    and at most half the velocity limit, started on it (q0, qd0 = q_d(0), qd_d(0)); a 10 % step of the effort limit from 1 s; the torque
    saturated at the effort limits; dt 1 ms, or finer where the arm's joint damping is stiff
    (`step_size.friction_step`)."""
    if plant is None:
        raise ValueError("scenario 'joint_tracking': parameter 'plant' is required (an arm, e.g. "
                         "jaxctrl.plants.from_urdf(path) or jaxctrl.plants.robot('panda'), or a "
                         f"plant name from {_plants.names()})")
    if isinstance(plant, str):
        plant = _plants.make(plant)
    if not isinstance(plant, _plants.AbstractManipulator):
        raise ValueError("scenario 'joint_tracking': parameter 'plant' must be a manipulator, got "
                         f"{plant!r}")
    n = plant.n_dof
    nan = np.full(n, np.nan)
    lower, upper = np.asarray(getattr(plant, "position_limits", np.stack([nan, nan], 1)),
                              dtype=float).T
    velocity = np.asarray(getattr(plant, "velocity_limits", nan), dtype=float)
    effort = np.asarray(getattr(plant, "effort_limits", nan), dtype=float)
    limited = np.isfinite(lower) & np.isfinite(upper)
    centre = _step_size.middle_of_ranges(plant)
    amplitude = np.where(limited, 0.25 * (upper - lower), _TRACKING_AMPLITUDE)
    amplitude = np.minimum(amplitude, _TRACKING_AMPLITUDE)
    amplitude = np.where(np.isfinite(velocity),
                         np.minimum(amplitude, 0.5 * velocity / _TRACKING_OMEGA), amplitude)
    phases = np.where(np.arange(n) % 2 == 0, 0.0, np.pi / 2)  # sin, cos, sin, ... as in §4.5
    reference = Sinusoids(amplitude[:, None], np.full((n, 1), _TRACKING_OMEGA), phases[:, None],
                          offsets=centre)
    effort = np.where(np.isfinite(effort), effort, 0.0)
    # the arm starts on the reference, velocity included: a start at rest against a 0.5 rad/s
    # reference is a transient that saturates the Panda's joints under any corrective gain
    # that also rejects the step
    spec = dict(plant=plant, reference=reference, q0=centre + amplitude * np.sin(phases),
                qd0=amplitude * _TRACKING_OMEGA * np.cos(phases), t1=5.0,
                dt=_step_size.friction_step(plant, centre), step_percent=10.0, step_of=effort,
                max_torque=float(effort.max()) if effort.any() else None)
    if np.all(effort > 0):
        spec["torque_limit"] = effort
    return spec


_TRACKING_AMPLITUDE, _TRACKING_OMEGA = 0.5, 1.0

_REGISTRY: dict[str, Callable[[], dict]] = {
    "single_link_ch2": _single_link_ch2,
    "two_link_ch3": _two_link_ch3,
    "three_link_ch3": _three_link_ch3,
    "otdirm_ch4_smc": lambda: _otdirm([0.0, 1.0, 1.0], [1.0, 0.0, 0.0], g=9.8),
    "otdirm_ch4": lambda: _otdirm([0.9, 0.1, 0.1], [0.0, 0.0, 0.0]),
    "otdirm_ch5": lambda: _otdirm([0.9, 0.1, 0.1], [0.0, 0.0, 0.0]),
    "two_link_lab": _two_link_lab,
    "joint_tracking": _joint_tracking,
}

_OVERRIDES = ("disturbance", "disturbance_percent", "friction", "t1", "dt", "q0", "qd0",
              "plant", "reference", "plant_params", "sample_rate", "quantisation", "torque_limit",
              "noise", "noise_seed", "speed_limit", "disturbance_feedforward", "disturbance_form")
_SAMPLING = ("sample_rate", "quantisation", "torque_limit", "noise")
_STEP_T = 1.0  # s, onset of the step disturbances


def _step_scenarios():
    return [k for k in names() if k == "joint_tracking" or "step_percent" in _REGISTRY[k]()]


def names() -> list[str]:
    """The registered scenario names."""
    return list(_REGISTRY)


def make(name: str, **overrides) -> Scenario:
    """Build scenario `name` with its thesis set-up, changed by `overrides` (see module doc)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios are {names()}")
    check_unknown(f"scenario {name!r}", overrides, _OVERRIDES)
    spec = (_joint_tracking(overrides.get("plant")) if name == "joint_tracking"
            else _REGISTRY[name]())
    if "torque_limit" in spec and "torque_limit" not in overrides:
        overrides = dict(overrides, torque_limit=spec["torque_limit"])
    elif overrides.get("torque_limit") is False:
        overrides = dict(overrides, torque_limit=None)
    spec.update({k: v for k, v in overrides.items() if k != "plant_params"})
    plant_params = dict(spec.get("plant_params", {}))
    plant_params.update(overrides.get("plant_params", {}))
    if "friction" in overrides:
        plant_params["friction"] = overrides["friction"]

    plant = spec["plant"]
    if isinstance(plant, str):
        if "friction" in plant_params and "friction" not in _plants.parameters(plant):
            plant_params.pop("friction")  # the single link has only motor viscous friction
        plant = _plants.make(plant, **plant_params)
    elif not isinstance(plant, _plants.AbstractPlant):
        raise ValueError(f"scenario {name!r}: parameter 'plant' must be a plant or a plant "
                         f"name from {_plants.names()}, got {plant!r}")
    n = plant.n_dof

    max_torque = spec.get("max_torque")
    if "disturbance" in overrides:
        disturbance = as_disturbance(overrides["disturbance"])
    elif "step_percent" in spec:
        percent = spec.get("disturbance_percent", spec["step_percent"])
        form = overrides.get("disturbance_form", "step")
        check_choice(f"scenario {name!r}", "disturbance_form", form, ("step", "proportional"))
        disturbance = (StepDisturbance.percent_of_max(percent, spec.get("step_of", max_torque), n,
                                                      t_step=_STEP_T) if form == "step"
                       else ProportionalDisturbance(0.01 * percent, t_step=_STEP_T))
    else:
        disturbance = spec["disturbance"]
    for label in ("disturbance_percent", "disturbance_form"):
        if label in overrides and "step_percent" not in spec:
            raise ValueError(f"scenario {name!r}: '{label}' applies only to the step "
                             f"scenarios {_step_scenarios()}")
    feedforward = overrides.get("disturbance_feedforward", False)
    if not isinstance(feedforward, bool):
        raise ValueError(f"scenario {name!r}: parameter 'disturbance_feedforward' must be True or "
                         f"False, got {feedforward!r}")
    if feedforward and isinstance(disturbance, ProportionalDisturbance):
        raise ValueError(f"scenario {name!r}: 'disturbance_feedforward' needs a disturbance "
                         "that does not depend on the torque (not disturbance_form='proportional')")

    def vec(label, value):
        arr = jnp.asarray(value, dtype=float)
        if arr.shape != (n,):
            raise ValueError(f"scenario {name!r}: parameter '{label}' must have shape ({n},), "
                             f"got {arr.shape}")
        return arr

    for label in ("t1", "dt"):
        value = spec[label]
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ValueError(f"scenario {name!r}: parameter '{label}' must be a number, got {value!r}")
    return Scenario(
        plant=plant,
        reference=spec["reference"],
        disturbance=disturbance,
        q0=vec("q0", spec["q0"]),
        qd0=vec("qd0", spec["qd0"]),
        t1=float(spec["t1"]),
        dt=float(spec["dt"]),
        name=name,
        max_torque=max_torque,
        sampling=_sampling(name, overrides, n, float(spec["dt"])),
        speed_limit=_speed_limit(name, overrides.get("speed_limit"), plant, spec["qd0"]),
        disturbance_feedforward=feedforward,
    )


def _speed_limit(name, value, plant, qd0):
    """The validated `speed_limit` override ((n,) array), or None."""
    if value is None:
        return None
    owner = f"scenario {name!r}"
    n = plant.n_dof
    arr = np.asarray(value, dtype=float) if not isinstance(value, bool) else np.asarray(np.nan)
    if arr.shape not in ((), (n,)) or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(f"{owner}: parameter 'speed_limit' must be a positive number of rad/s "
                         f"or {n} of them (one per joint), got {value!r}")
    if not isinstance(plant, _plants.AbstractManipulator):
        raise ValueError(f"{owner}: parameter 'speed_limit' needs a rigid arm (state (q, qd)), "
                         f"got plant {type(plant).__name__}")
    arr = np.broadcast_to(arr, (n,))
    if np.any(np.abs(np.asarray(qd0, dtype=float)) > arr):
        raise ValueError(f"{owner}: parameter 'qd0' ({np.asarray(qd0).tolist()}) exceeds "
                         f"'speed_limit' ({arr.tolist()} rad/s)")
    return jnp.asarray(arr)


def _sampling(name, overrides, n, dt):
    """The `Sampling` of the digital-implementation overrides, validated (None if none)."""
    if not any(overrides.get(k) is not None for k in _SAMPLING):
        if overrides.get("noise_seed") is not None:
            raise ValueError(f"scenario {name!r}: parameter 'noise_seed' needs 'noise'")
        return None
    owner = f"scenario {name!r}"
    rate = overrides.get("sample_rate")
    if rate is not None:
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (
                math.isfinite(rate) and rate > 0):
            raise ValueError(f"{owner}: parameter 'sample_rate' must be a positive number of Hz, "
                             f"got {rate!r}")
        rate = float(rate)

    def positive(label):
        value = overrides.get(label)
        if value is None:
            return None
        arr = np.asarray(value, dtype=float)
        if arr.shape not in ((), (n,)) or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
            raise ValueError(f"{owner}: parameter {label!r} must be a positive number or {n} "
                             f"positive numbers (one per joint), got {value!r}")
        return jnp.asarray(arr)

    noise = positive("noise")
    seed = overrides.get("noise_seed")
    seed = 0 if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{owner}: parameter 'noise_seed' must be an integer, got {seed!r}")
    sampling = Sampling(sample_rate=rate, quantisation=positive("quantisation"),
                        torque_limit=positive("torque_limit"), noise=noise,
                        key=None if noise is None else jax.random.PRNGKey(int(seed)))
    sampling.period_steps(dt, owner)  # the period is a whole number of steps
    return sampling
