"""Controller specifications: tunable gains, default gain sets per plant, options, builder.

`make(name, plant, gains=..., **kwargs)` splits kwargs into gains (per joint; a scalar
broadcasts) and options (static choices such as the switching function), validates both before
anything is traced, and builds the controller on the plant's nominal model.

Gain sets (`gains=`):
- "default": the gains jaxctrl tuned itself on the thesis scenario where the printed ones do
  not track there (`data/tuned_gains.json`, with the command that produced them), else the
  printed ones, else the generic ones, with K_w, phi and the model-based laws' surface gains
  sized to the arm's effort limits where it carries them (an arm from its URDF, `_sized.py`);
- "thesis": the gains the thesis prints for this controller on this plant (an error where it
  prints none);
- "generic": the documented generic defaults (they stabilise every plant without disturbance).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from .._validation import check_choice, check_nonnegative, check_positive, check_unknown
from ..disturbances import AbstractDisturbance
from ._base import per_joint
from ._sized import sized_to_arm


@dataclasses.dataclass(frozen=True)
class ControllerSpec:
    """How to build one registered controller."""

    gains: tuple[str, ...]
    build: Callable  # (model, gains: dict, options: dict) -> controller
    generic: dict  # generic default gains
    thesis: dict = dataclasses.field(default_factory=dict)  # plant name -> default gains
    options: dict = dataclasses.field(default_factory=dict)  # option -> default
    choices: dict = dataclasses.field(default_factory=dict)  # option -> allowed values
    nonnegative: tuple[str, ...] = ()  # gains allowed to be 0
    tuned: dict = dataclasses.field(default_factory=dict)  # plant name -> gains jaxctrl tuned
    doc: str = ""
    # on an arm the thesis never tuned (`_sized.py`): the surface gains raised with K_w, and
    # the gain that divides phi where the (default) surface is an error, not a rate
    sized_rates: dict = dataclasses.field(default_factory=dict)
    error_layer: str | None = None
    layer_per_step: bool = True  # the sized layer's rate follows the arm's step (neural: no)

    def defaults_for(self, plant, gains: str = "default", owner: str = "controller",
                     options: dict | None = None) -> dict:
        """The gain set `gains` ("default", "thesis", "generic") for this plant; `options`
        (the law's, where known) decide whether TSMC's surface is the nonsingular one."""
        check_choice(owner, "gains", gains, GAIN_SETS)
        plant_name = getattr(plant, "name", "")
        if gains == "generic":
            return dict(self.generic)
        if gains == "thesis":
            if plant_name not in self.thesis:
                raise ValueError(f"{owner}: parameter 'gains': the thesis prints no gains for "
                                 f"plant {plant_name!r}; it prints them for "
                                 f"{sorted(self.thesis) or 'no plant'} (use gains='default' "
                                 "or 'generic')")
            return dict(self.thesis[plant_name])
        if plant_name not in self.thesis and plant_name not in self.tuned:
            # the sized gains are the default surface's, rates and error layer alike (TSMC's
            # printed surface s = ed + sig(e)^a / lambda is a rate, like the others)
            default_surface = (options or {}).get("surface", "nonsingular") == "nonsingular"
            error_layer = self.error_layer if default_surface else None
            rates = self.sized_rates if default_surface else {}
            # the printed observer-based law reuses Lambda3 as its linear gain: left generic
            observer = (options or {}).get("law_form", "jaxctrl") != "printed"
            return sized_to_arm(dict(self.generic), plant, rates, error_layer,
                                self.layer_per_step, observer)
        printed = self.thesis.get(plant_name, self.generic)
        return {**printed, **self.tuned.get(plant_name, {})}


GAIN_SETS = ("default", "thesis", "generic")


def build(name: str, spec: ControllerSpec, plant, kwargs: dict, gains: str = "default"):
    owner = f"controller {name!r}"
    check_unknown(owner, kwargs, (*spec.gains, *spec.options))
    n = plant.n_dof
    options = {}
    for option, default in spec.options.items():
        value = kwargs.get(option, default)
        if option in spec.choices:
            check_choice(owner, option, value, spec.choices[option])
        if option == "disturbance_feedforward" and value is not None and not isinstance(
                value, AbstractDisturbance):
            raise ValueError(f"{owner}: parameter 'disturbance_feedforward' must be None or an "
                             f"AbstractDisturbance, got {value!r}")
        options[option] = value
    defaults = spec.defaults_for(plant, gains, owner, options)
    gains = {}
    for gain in spec.gains:
        value = per_joint(owner, gain, kwargs.get(gain, defaults[gain]), n)
        (check_nonnegative if gain in spec.nonnegative else check_positive)(owner, gain, value)
        gains[gain] = value
    return spec.build(plant.nominal_model, gains, options)
