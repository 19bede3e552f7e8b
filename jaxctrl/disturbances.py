"""Torque disturbances tau_d(t) and multiplicative parameter uncertainty.

The disturbance is added to the control torque at the plant input (Eq. 3.24's convention):
the plant is driven by tau + tau_d(t).

- `NoDisturbance`: tau_d = 0.
- `StepDisturbance`: tau_d = magnitude for t >= t_step. `StepDisturbance.percent_of_max`
  builds the thesis's "x % torque disturbance": x % of the plant's maximum operating torque
  (reading 10, docs/thesis-readings.md; §3.4: 10 % of 0.8e4 N m = 800 N m on each joint of the 2-DOF arm).
- `SinusoidalDisturbance`: tau_d = amplitude sin(omega t + phase) (the thesis's
  [5, 0.5, 0.5] sin 5t on the OTDIRM, [0.5, 0.55] sin 5t on the lab arm).
- `FunctionDisturbance`: any user function of t.

`perturb_parameters(plant, key, relative)` multiplies every physical parameter of a plant by an
independent factor drawn uniformly from [1 - relative, 1 + relative]; `vmap` it over keys for a
batch of uncertain plants.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp

from ._custom_types import Array, Vector
from ._validation import check_nonnegative


class AbstractDisturbance(eqx.Module):
    """A joint torque disturbance tau_d(t)."""

    @abc.abstractmethod
    def __call__(self, t, n_dof: int) -> Vector:
        """tau_d at time t for an n_dof plant."""

    def on_torque(self, t, tau) -> Vector:
        """tau_d at time t beside the law's torque tau ((n,) or a list of n entries): the
        closed loop asks this; only a torque-dependent disturbance reads tau."""
        return self(t, len(tau))


class NoDisturbance(AbstractDisturbance):
    """tau_d = 0."""

    def __call__(self, t, n_dof: int) -> Vector:
        return jnp.zeros(n_dof, dtype=jnp.result_type(t, float))


class StepDisturbance(AbstractDisturbance):
    """tau_d = magnitude (per joint) for t >= t_step, zero before."""

    magnitude: Array
    t_step: Array

    def __init__(self, magnitude, t_step=0.0):
        self.magnitude = jnp.atleast_1d(jnp.asarray(magnitude, dtype=float))
        self.t_step = jnp.asarray(t_step, dtype=float)

    @classmethod
    def percent_of_max(cls, percent, max_torque, n_dof: int, t_step=0.0) -> "StepDisturbance":
        """A step of `percent` % of `max_torque` on each of `n_dof` joints (reading 10)."""
        check_nonnegative("StepDisturbance", "percent", percent)
        check_nonnegative("StepDisturbance", "max_torque", max_torque)
        magnitude = jnp.full(n_dof, 0.01 * jnp.asarray(percent, dtype=float) * max_torque)
        return cls(magnitude, t_step)

    def __call__(self, t, n_dof: int) -> Vector:
        on = (t >= self.t_step).astype(self.magnitude.dtype)
        return jnp.broadcast_to(self.magnitude * on, (n_dof,))


class ProportionalDisturbance(AbstractDisturbance):
    """tau_d = fraction * tau for t >= t_step: a disturbance proportional to the law's own
    torque (an actuator gain error of `fraction`), the reading of Ch 3's "x % disturbance in
    the input torque" under which J hardly depends on x (`scenarios.make(...,
    disturbance_form="proportional")`)."""

    fraction: Array
    t_step: Array

    def __init__(self, fraction, t_step=0.0):
        check_nonnegative("ProportionalDisturbance", "fraction", fraction)
        self.fraction = jnp.asarray(fraction, dtype=float)
        self.t_step = jnp.asarray(t_step, dtype=float)

    def __call__(self, t, n_dof: int) -> Vector:
        raise TypeError("ProportionalDisturbance depends on the law's torque: call "
                        "on_torque(t, tau)")

    def on_torque(self, t, tau) -> Vector:
        on = (t >= self.t_step).astype(self.fraction.dtype)
        return self.fraction * on * jnp.stack(list(tau))


class SinusoidalDisturbance(AbstractDisturbance):
    """tau_d = amplitude sin(omega t + phase), per joint."""

    amplitude: Array
    omega: Array
    phase: Array

    def __init__(self, amplitude, omega=5.0, phase=0.0):
        self.amplitude = jnp.atleast_1d(jnp.asarray(amplitude, dtype=float))
        self.omega = jnp.asarray(omega, dtype=float)
        self.phase = jnp.asarray(phase, dtype=float)

    def __call__(self, t, n_dof: int) -> Vector:
        return jnp.broadcast_to(self.amplitude * jnp.sin(self.omega * t + self.phase), (n_dof,))


class FunctionDisturbance(AbstractDisturbance):
    """Any user function t -> tau_d (n,) (must be a JAX-traceable function)."""

    fn: object = eqx.field(static=True)

    def __call__(self, t, n_dof: int) -> Vector:
        return jnp.broadcast_to(jnp.asarray(self.fn(t)), (n_dof,))


def as_disturbance(value) -> AbstractDisturbance:
    """None -> NoDisturbance; a disturbance -> itself; a callable -> FunctionDisturbance."""
    if value is None or value is False:
        return NoDisturbance()
    if isinstance(value, AbstractDisturbance):
        return value
    if callable(value):
        return FunctionDisturbance(value)
    raise ValueError(
        "parameter 'disturbance' must be None, an AbstractDisturbance or a function of t, "
        f"got {value!r}"
    )


def perturb_parameters(plant, key, relative=0.1, names=None):
    """Multiply the plant's physical parameters by factors ~ U[1 - relative, 1 + relative].

    `names` defaults to `plant.parameter_names` (masses, lengths, inertias). Every element of
    an array parameter gets its own factor. Works under `vmap` over `key`:

        >>> keys = jax.random.split(jax.random.key(0), 16)
        >>> plants = jax.vmap(lambda k: perturb_parameters(arm, k, 0.1))(keys)  # doctest: +SKIP
    """
    check_nonnegative("perturb_parameters", "relative", relative)
    if not isinstance(relative, jax.core.Tracer) and float(relative) >= 1.0:
        raise ValueError(f"perturb_parameters: parameter 'relative' must be < 1, got {relative}")
    names = tuple(plant.parameter_names if names is None else names)
    unknown = [n for n in names if n not in plant.parameter_names]
    if unknown:
        raise ValueError(
            f"perturb_parameters: unknown parameter(s) {unknown}; "
            f"valid parameters are {list(plant.parameter_names)}"
        )
    keys = jax.random.split(key, len(names))
    values = []
    for k, name in zip(keys, names):
        v = getattr(plant, name)
        factor = jax.random.uniform(k, jnp.shape(v), dtype=jnp.result_type(v, float),
                                    minval=1.0 - relative, maxval=1.0 + relative)
        values.append(v * factor)
    return eqx.tree_at(lambda p: [getattr(p, n) for n in names], plant, values)
