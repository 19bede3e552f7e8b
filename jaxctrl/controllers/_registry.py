"""Controller specifications: tunable gains, thesis defaults per plant, options, builder.

`make(name, plant, **kwargs)` splits kwargs into gains (per joint; a scalar broadcasts) and
options (static choices such as the switching function), validates both before anything is
traced, and builds the controller on the plant's nominal model.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

from .._validation import check_choice, check_nonnegative, check_positive, check_unknown
from ..disturbances import AbstractDisturbance
from ._base import per_joint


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
    doc: str = ""

    def defaults_for(self, plant) -> dict:
        return dict(self.thesis.get(getattr(plant, "name", ""), self.generic))


def build(name: str, spec: ControllerSpec, plant, kwargs: dict):
    owner = f"controller {name!r}"
    check_unknown(owner, kwargs, (*spec.gains, *spec.options))
    n = plant.n_dof
    defaults = spec.defaults_for(plant)
    gains = {}
    for gain in spec.gains:
        value = per_joint(owner, gain, kwargs.get(gain, defaults[gain]), n)
        (check_nonnegative if gain in spec.nonnegative else check_positive)(owner, gain, value)
        gains[gain] = value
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
    return spec.build(plant.nominal_model, gains, options)
