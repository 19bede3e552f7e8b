"""The controller interface (DESIGN.md): gains as fields, internal state threaded by the caller.

    init(scenario)                                  -> state      (a pytree; `no_state` for none)
    __call__(t, measurement, reference, state)      -> tau        (control torque, (n,))
    state_derivative(t, measurement, reference, state) -> d state / dt
    torque_and_derivative(t, measurement, reference, state) -> (tau, d state / dt)
    torque_entries_and_derivative(...)              -> ([tau_i], d state / dt), or None
    outputs(t, measurement, reference, state)       -> dict of extra signals for the Trajectory

Integral terms, adaptation laws and observer states are ODE states integrated together with
the plant by `jaxctrl.simulate`. A controller holds the *nominal* model it was designed on
(`model`), so simulating it on a perturbed plant tests its robustness.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Vector
from ..plants import AbstractManipulator


class Measurement(NamedTuple):
    """What the controller sees of the plant: joint positions and velocities."""

    q: Vector
    qd: Vector


class AbstractController(eqx.Module):
    """Base class of every controller."""

    model: eqx.AbstractVar[AbstractManipulator]

    @abc.abstractmethod
    def init(self, scenario):
        """The initial controller state for `scenario`."""

    @abc.abstractmethod
    def __call__(self, t, measurement: Measurement, reference, state) -> Vector:
        """The control torque tau."""

    @abc.abstractmethod
    def state_derivative(self, t, measurement: Measurement, reference, state):
        """Time derivative of the controller state (same structure as `init`'s)."""

    def torque_and_derivative(self, t, measurement: Measurement, reference, state):
        """(tau, d state / dt) in one evaluation: what the closed loop calls at every stage.
        The default calls both methods; a law whose torque and state derivative share work
        (a surface, a network's activations, an observer's estimate) computes it once."""
        return (self(t, measurement, reference, state),
                self.state_derivative(t, measurement, reference, state))

    def torque_entries_and_derivative(self, t, measurement: Measurement, reference, state):
        """([tau_1, ..., tau_n], d state / dt): the torque as a list of per-joint values, for
        the closed loop's entry-wise path (`fast_paths.kernels.entry_wise`), or None where the
        law has no such form (the default: the closed loop then calls
        `torque_and_derivative`). Must give `torque_and_derivative`'s values to rounding."""
        return None

    def outputs(self, t, measurement: Measurement, reference, state) -> dict:
        """Extra signals recorded in the Trajectory (sliding variables, estimates, ...)."""
        return {}


def joint_gain(gain, i: int, n: int):
    """Joint i's value of a gain given per joint ((n,)) or for all joints (a scalar)."""
    return jnp.broadcast_to(gain, (n,))[i] if jnp.ndim(gain) else gain


def no_state(scenario):
    """The state of a stateless controller: an empty array (diffrax's saving needs an array
    leaf; an empty tuple breaks `diffeqsolve`'s checkpointed loop). Its derivative is itself."""
    return jnp.zeros((0,), dtype=jnp.result_type(scenario.q0))


def per_joint(owner: str, name: str, value, n: int):
    """Broadcast a scalar or (n,) gain to an (n,) array, with a clear error otherwise."""
    arr = jnp.asarray(value, dtype=float)
    if arr.ndim == 0:
        return jnp.full((n,), arr)
    if arr.shape != (n,):
        raise ValueError(
            f"{owner}: gain '{name}' must be a scalar or have shape ({n},), got {arr.shape}"
        )
    return arr
