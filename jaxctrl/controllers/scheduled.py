"""Learned gain scheduling: ABSMC (2.50)-(2.57), NN-APIDSMCB (3.16)-(3.19), ANFIS-APIDSMCB
(3.20)-(3.23).

    gains(t) = max(model_k(level), floor)  for each scheduled gain k,   tau = base law at gains(t)

`Scheduled(base, models, gains)` is any controller whose listed gains (names of the base's
fields, as `tune.objective` reads them: `"K_w"` shared by the joints, `"K_w[1]"` one joint)
are written, at every evaluation of the law, from learned models of a scheduling variable.

The scheduling variable is the disturbance level in % of the maximum torque, as in the thesis
(§2.6, §3.3: the ANFIS / MLP inputs are the disturbance percentages of the PSO data sets). The
thesis treats it as known (announced, or measured by a load sensor); jaxctrl keeps it as the
field `level`, set with `at_level(level)` or read from a scenario's step disturbance with
`for_scenario(scenario)` (its magnitude over the scenario's maximum torque). Being an array
leaf it can be vmapped over, and gradients flow through the models' weights.

A model is any callable from the input `(1,)` to a scalar (an `ANFIS`, a scalar `MLP`), one per
gain; or one callable returning all the gains at once (a multi-output `MLP`). `floor` keeps a
gain a model extrapolates below zero valid (phi = 0 would divide by zero).
"""

from __future__ import annotations

from typing import Callable, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .. import _addressing
from .._custom_types import Array
from ..disturbances import StepDisturbance
from ..plants import AbstractManipulator
from ._base import AbstractController


class Scheduled(AbstractController):
    """`base` with `gains` set by `models` from the scheduling variable `level`."""

    model: AbstractManipulator
    base: AbstractController
    models: tuple
    level: Array
    gains: tuple = eqx.field(static=True)
    parameters: tuple = eqx.field(static=True)
    joint_model: bool = eqx.field(static=True)
    floor: float = eqx.field(static=True)

    def __init__(self, base: AbstractController, models, gains: Sequence[str], level=0.0,
                 floor: float = 1e-6):
        owner = "controllers.Scheduled"
        if not isinstance(base, AbstractController):
            raise ValueError(f"{owner}: parameter 'base' must be an AbstractController, got "
                             f"{type(base).__name__}")
        if isinstance(gains, str):
            gains = [g for g in gains.split(",") if g.strip()]
        gains = tuple(str(g).strip() for g in gains)
        if not gains:
            raise ValueError(f"{owner}: parameter 'gains' must name at least one gain of the base")
        parameters = tuple(_addressing.from_name(owner, base, g) for g in gains)
        if callable(models) and not isinstance(models, (list, tuple)):
            models, joint = (models,), len(gains) > 1
        else:
            models, joint = tuple(models), False
            if len(models) != len(gains):
                raise ValueError(f"{owner}: {len(models)} models for {len(gains)} gains {list(gains)}: "
                                 "give one model per gain, or one model returning all of them")
        for m in models:
            if not callable(m):
                raise ValueError(f"{owner}: every model must be callable (level -> gain), got "
                                 f"{type(m).__name__}")
        if not (np.isfinite(floor) and floor >= 0):
            raise ValueError(f"{owner}: parameter 'floor' must be a number >= 0, got {floor!r}")
        self.model = base.model
        self.base = base
        self.models = models
        self.level = jnp.asarray(level, dtype=float)
        self.gains = gains
        self.parameters = parameters
        self.joint_model = joint
        self.floor = float(floor)

    def at_level(self, level) -> "Scheduled":
        """The same controller scheduled at disturbance level `level` (% of maximum torque)."""
        return eqx.tree_at(lambda c: c.level, self, jnp.asarray(level, dtype=float))

    def for_scenario(self, scenario) -> "Scheduled":
        """Scheduled at the level of `scenario`'s step disturbance (% of its maximum torque)."""
        dist = scenario.disturbance
        if not isinstance(dist, StepDisturbance) or scenario.max_torque is None:
            raise ValueError("controllers.Scheduled.for_scenario: the scenario needs a step "
                             "disturbance and a maximum torque (the level is their ratio)")
        return self.at_level(100.0 * jnp.max(jnp.abs(dist.magnitude)) / scenario.max_torque)

    def scheduled_gains(self) -> Array:
        """The gains (len(gains),) the models give at `level`, floored."""
        x = jnp.atleast_1d(self.level)
        if self.joint_model:
            values = jnp.reshape(self.models[0](x), (len(self.gains),))
        else:
            values = jnp.stack([jnp.reshape(m(x), ()) for m in self.models])
        return jnp.maximum(values, self.floor)

    def scheduled_base(self) -> AbstractController:
        """The base law with the scheduled gains written in."""
        return _addressing.apply(self.parameters, self.base, self.scheduled_gains())

    def init(self, scenario):
        return self.base.init(scenario)

    def __call__(self, t, measurement, reference, state):
        return self.scheduled_base()(t, measurement, reference, state)

    def state_derivative(self, t, measurement, reference, state):
        return self.scheduled_base().state_derivative(t, measurement, reference, state)

    def torque_and_derivative(self, t, measurement, reference, state):
        return self.scheduled_base().torque_and_derivative(t, measurement, reference, state)

    def outputs(self, t, measurement, reference, state) -> dict:
        out = dict(self.scheduled_base().outputs(t, measurement, reference, state))
        out["scheduled_gains"] = self.scheduled_gains()
        return out


def constant_model(value: float) -> Callable:
    """A model that ignores the level (a fixed gain inside a Scheduled controller)."""
    return _Constant(jnp.asarray(value, dtype=float))


class _Constant(eqx.Module):
    value: Array

    def __call__(self, x):
        return self.value
