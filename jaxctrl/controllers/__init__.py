"""Controllers by name: `names()` and `make(name, plant, **gains)`.

Gains are per joint (a scalar broadcasts). Defaults depend on the plant: the thesis's gains
where the thesis tuned that controller for that plant, documented generic defaults elsewhere
(see each controller's docstring).
"""

from __future__ import annotations

import inspect
from typing import Callable

from .._validation import check_nonnegative, check_positive, check_unknown
from ..disturbances import AbstractDisturbance
from ..plants import AbstractPlant
from ._base import AbstractController as AbstractController
from ._base import Measurement as Measurement
from ._base import per_joint
from .pid import PD as PD
from .pid import PID as PID
from .pid import Zero as Zero
from .pid import computed_torque as computed_torque

# The thesis's PID gains (ISTE, 10 % disturbance): Table 3.4.2 (2-DOF), Table 3.5.1 (3-DOF).
_PID_THESIS = {
    "two_link": dict(Kp=[814.9, 380.2], Ki=[631.5, 427.6], Kd=[745.1, 169.7]),
    "three_link_planar": dict(Kp=[627.3, 380.2, 516.2], Ki=[631.5, 427.6, 520.4],
                              Kd=[745.1, 169.7, 871.2]),
}
_PID_GENERIC = dict(Kp=300.0, Ki=1000.0, Kd=30.0)  # poles (s + 10)^3
_PD_GENERIC = dict(Kp=100.0, Kd=20.0)  # poles (s + 10)^2


def _gains(owner, plant, given, defaults, allowed, nonnegative=()):
    check_unknown(owner, given, (*allowed, "disturbance_feedforward"))
    n = plant.n_dof
    gains = {}
    for name in allowed:
        value = per_joint(owner, name, given.get(name, defaults[name]), n)
        (check_nonnegative if name in nonnegative else check_positive)(owner, name, value)
        gains[name] = value
    feedforward = given.get("disturbance_feedforward")
    if feedforward is not None and not isinstance(feedforward, AbstractDisturbance):
        raise ValueError(f"{owner}: parameter 'disturbance_feedforward' must be None or an "
                         f"AbstractDisturbance, got {feedforward!r}")
    gains["disturbance_feedforward"] = feedforward
    return gains


def _pid(plant, **gains) -> PID:
    defaults = _PID_THESIS.get(getattr(plant, "name", ""), _PID_GENERIC)
    g = _gains("controller 'pid'", plant, gains, defaults, ("Kp", "Ki", "Kd"), ("Ki",))
    return PID(model=plant.nominal_model, **g)


def _pd(plant, **gains) -> PD:
    g = _gains("controller 'pd'", plant, gains, _PD_GENERIC, ("Kp", "Kd"))
    return PD(model=plant.nominal_model, **g)


def _zero(plant, **gains) -> Zero:
    check_unknown("controller 'zero'", gains, ())
    return Zero(model=plant.nominal_model)


_REGISTRY: dict[str, Callable[..., AbstractController]] = {
    "zero": _zero,
    "pd": _pd,
    "pid": _pid,
}

_GAIN_NAMES = {"zero": (), "pd": ("Kp", "Kd"), "pid": ("Kp", "Ki", "Kd")}


def names() -> list[str]:
    """The registered controller names."""
    return list(_REGISTRY)


def gain_names(name: str) -> tuple[str, ...]:
    """The tunable gains of controller `name`."""
    _check_name(name)
    return _GAIN_NAMES[name]


def _check_name(name):
    if name not in _REGISTRY:
        raise ValueError(f"unknown controller {name!r}; valid controllers are {names()}")


def make(name: str, plant: AbstractPlant, **gains) -> AbstractController:
    """Build controller `name` for `plant` (its nominal model), gains overriding the defaults."""
    _check_name(name)
    if not isinstance(plant, AbstractPlant):
        raise ValueError(f"controller {name!r}: parameter 'plant' must be a jaxctrl plant, "
                         f"got {type(plant).__name__}")
    return _REGISTRY[name](plant, **gains)
