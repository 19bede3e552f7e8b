"""Controllers by name: `names()` and `make(name, plant, **gains_and_options)`.

Gains are per joint (a scalar broadcasts). Defaults depend on the plant: the thesis's gains
where the thesis tuned that controller for that plant, documented generic defaults elsewhere
(`jaxctrl.controllers._catalogue`). `gain_names(name)` lists the tunable gains,
`defaults(name, plant)` the values `make` would use, `nonnegative_gains(name)` those that may be 0.
"""

from __future__ import annotations

from ..plants import AbstractPlant
from ._base import AbstractController as AbstractController
from ._base import Measurement as Measurement
from ._base import no_state as no_state
from ._base import per_joint as per_joint
from ._catalogue import CATALOGUE
from ._registry import build as _build
from .pid import PD as PD
from .pid import PID as PID
from .pid import Zero as Zero
from .pid import computed_torque as computed_torque
from .smc import SlidingModeController as SlidingModeController
from .neural import NeuralSlidingModeController as NeuralSlidingModeController
from .observer import NNAO as NNAO
from .observer import Observed as Observed
from .scheduled import Scheduled as Scheduled
from . import surfaces as surfaces
from .powers import sig_power as sig_power
from .switching import switch as switch


_THESIS_SCENARIO = {
    "zero": "two_link_ch3", "pd": "two_link_ch3", "pid": "two_link_ch3", "smc": "otdirm_ch4_smc",
    "smcb": "two_link_ch3", "pidsmcb": "two_link_ch3", "bsmc": "otdirm_ch4", "ibsmc": "otdirm_ch4",
    "tsmc": "otdirm_ch5", "btsmc": "otdirm_ch5", "ibtsmc": "otdirm_ch5",
    "absmc": "single_link_ch2", "nn_apidsmcb": "two_link_ch3", "anfis_apidsmcb": "two_link_ch3",
}


def thesis_scenario(name: str) -> str:
    """The scenario the thesis evaluates controller `name` on (NN/NNAO variants: their base's)."""
    _check_name(name)
    if name in _THESIS_SCENARIO:
        return _THESIS_SCENARIO[name]
    return _THESIS_SCENARIO[name.replace("nnao", "").replace("nn", "")]


def names() -> list[str]:
    """The registered controller names."""
    return list(CATALOGUE)


def _check_name(name):
    if name not in CATALOGUE:
        raise ValueError(f"unknown controller {name!r}; valid controllers are {names()}")


def gain_names(name: str) -> tuple[str, ...]:
    """The tunable gains of controller `name`."""
    _check_name(name)
    return CATALOGUE[name].gains


def nonnegative_gains(name: str) -> tuple[str, ...]:
    """The gains of controller `name` that may be 0 (the others must be > 0)."""
    _check_name(name)
    return CATALOGUE[name].nonnegative


def defaults(name: str, plant: AbstractPlant) -> dict:
    """The default gains `make(name, plant)` uses for this plant."""
    _check_name(name)
    return CATALOGUE[name].defaults_for(plant)


def make(name: str, plant: AbstractPlant, **kwargs) -> AbstractController:
    """Build controller `name` for `plant` (its nominal model); kwargs override gains/options."""
    _check_name(name)
    if not isinstance(plant, AbstractPlant):
        raise ValueError(f"controller {name!r}: parameter 'plant' must be a jaxctrl plant, "
                         f"got {type(plant).__name__}")
    return _build(name, CATALOGUE[name], plant, kwargs)
