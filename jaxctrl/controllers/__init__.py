"""Controllers by name: `names()` and `make(name, plant, gains="default", **gains_and_options)`.

Gains are per joint (a scalar broadcasts). Defaults depend on the plant (`gains=`):
- "default": every registered controller tracks on the thesis scenarios it is used in
  (`thesis_scenarios(name)`, tested): the thesis's printed gains where they do, else gains
  jaxctrl tuned on that scenario (`tuned_gains(name, plant)` says how), generic ones elsewhere,
  sized to the arm on one from its URDF with effort limits (`jaxctrl.controllers._sized`: the
  corrective gain to a 10 % effort step, surfaces, layers, k1 and observer to rates the
  arm's `joint_tracking` step resolves);
- "thesis": the printed gains (Tables 2.7.x, 3.4.x, 3.5.x, §4.5-5.13), one option away;
- "generic": documented generic defaults (`jaxctrl.controllers._catalogue`).
`gain_names(name)` lists the tunable gains, `defaults(name, plant, gains)` the values `make`
would use, `nonnegative_gains(name)` those that may be 0.
"""

from __future__ import annotations

from ..plants import AbstractPlant
from ._base import AbstractController as AbstractController
from ._base import Measurement as Measurement
from ._base import no_state as no_state
from ._base import per_joint as per_joint
from . import _tuned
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


_CH4_5 = {"smc": ("otdirm_ch4_smc",), "bsmc": ("otdirm_ch4", "two_link_lab"),
          "ibsmc": ("otdirm_ch4",), "tsmc": ("otdirm_ch5",), "btsmc": ("otdirm_ch5",),
          "ibtsmc": ("otdirm_ch5",)}
_ARMS = ("two_link_ch3", "three_link_ch3")
# the thesis scenarios each controller is used in (Ch 2: single link; Ch 3: the arms at the
# printed 10 %; Ch 4-5: the OTDIRM, §4.8.2 the laboratory arm)
THESIS_SCENARIOS = {
    "zero": (), "pd": ("single_link_ch2",), "pid": ("single_link_ch2", *_ARMS),
    "smc": (*_ARMS, "otdirm_ch4_smc"), "smcb": _ARMS, "pidsmcb": _ARMS,
    "bsmc": ("single_link_ch2", "otdirm_ch4", "two_link_lab"), "ibsmc": ("otdirm_ch4",),
    "tsmc": ("otdirm_ch5",), "btsmc": ("otdirm_ch5",), "ibtsmc": ("otdirm_ch5",),
    "absmc": ("single_link_ch2",), "nn_apidsmcb": _ARMS, "anfis_apidsmcb": _ARMS,
    **{prefix + base: scns for base, scns in _CH4_5.items() for prefix in ("nn", "nnao")},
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


def defaults(name: str, plant: AbstractPlant, gains: str = "default") -> dict:
    """The gains `make(name, plant, gains=gains)` uses for this plant."""
    _check_name(name)
    return CATALOGUE[name].defaults_for(plant, gains, f"controller {name!r}")


def tuned_gains(name: str, plant: AbstractPlant) -> dict | None:
    """How jaxctrl's own default gains for `name` on `plant` were found (scenario, command,
    cost, tail errors with them and with the printed gains), or None where the defaults are
    the printed (or generic) ones."""
    _check_name(name)
    return _tuned.record(name, getattr(plant, "name", ""))


def thesis_scenarios(name: str) -> tuple[str, ...]:
    """The thesis scenarios controller `name` is used in (where its defaults must track)."""
    _check_name(name)
    return THESIS_SCENARIOS[name]


def make(name: str, plant: AbstractPlant, gains: str = "default", **kwargs) -> AbstractController:
    """Build controller `name` for `plant` (its nominal model); kwargs override gains/options.

    gains: the gain set the unset gains come from: "default", "thesis" (printed) or "generic".
    """
    _check_name(name)
    if not isinstance(plant, AbstractPlant):
        raise ValueError(f"controller {name!r}: parameter 'plant' must be a jaxctrl plant, "
                         f"got {type(plant).__name__}")
    return _build(name, CATALOGUE[name], plant, kwargs, gains)
