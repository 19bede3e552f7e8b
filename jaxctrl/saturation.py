"""The actuator's torque saturation on the continuous loop.

A scenario whose only implementation effect is a torque limit (`scenarios.make(...,
torque_limit=L)` without `sample_rate`, `quantisation` or `noise`) is an analog actuator that
cannot exceed L: `simulate` wraps the controller in `Saturated`,

    tau(t) = clip(controller(t, (q, qd), r(t), c), -L, L),      dc/dt = controller's own,

evaluated at every solver stage like the unsaturated law (exact velocity, no hold, any solver).
The digital loop (`jaxctrl.digital`) clips its held torque instead, at its samples, with the
encoder's backward-difference velocity: that is the laboratory arm's implementation, not a
property of the motor. The clip's derivative is 0 outside the limit and 1 inside, so gradients
see the unsaturated paths.
"""

from __future__ import annotations

import jax.numpy as jnp

from ._custom_types import Array
from .controllers import AbstractController


class Saturated(AbstractController):
    """`controller` with its torque clipped to [-torque_limit, torque_limit] (module doc)."""

    controller: AbstractController
    torque_limit: Array  # N m, per joint or shared

    def __init__(self, controller: AbstractController, torque_limit):
        self.controller = controller
        self.torque_limit = torque_limit

    @property
    def model(self):
        return self.controller.model

    def _clip(self, tau):
        return jnp.clip(tau, -self.torque_limit, self.torque_limit)

    def init(self, scenario):
        return self.controller.init(scenario)

    def __call__(self, t, measurement, reference, state):
        return self._clip(self.controller(t, measurement, reference, state))

    def state_derivative(self, t, measurement, reference, state):
        return self.controller.state_derivative(t, measurement, reference, state)

    def torque_and_derivative(self, t, measurement, reference, state):
        tau, d = self.controller.torque_and_derivative(t, measurement, reference, state)
        return self._clip(tau), d

    def torque_entries_and_derivative(self, t, measurement, reference, state):
        found = self.controller.torque_entries_and_derivative(t, measurement, reference, state)
        if found is None:
            return None
        entries, d = found
        lim = jnp.broadcast_to(self.torque_limit, (len(entries),))
        return [jnp.clip(e, -lim[i], lim[i]) for i, e in enumerate(entries)], d

    def outputs(self, t, measurement, reference, state):
        return self.controller.outputs(t, measurement, reference, state)
