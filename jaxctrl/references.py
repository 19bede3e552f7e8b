"""Desired joint trajectories q_d(t) with exact first and second derivatives.

A reference is a Module whose call returns a `ReferenceSample` (q_d, qd_d, qdd_d). The thesis's
references are sums of sinusoids (`Sinusoids`: sin t, cos t, the §3.5 multi-sines) and a unit
step for the single link (`Step`); `Triangle`, `SmoothedSquare` and `Chirp` are the thesis's
future-work inputs (§6.2). Derivatives are analytic for `Sinusoids`, `Step` and `Triangle`
and exact forward-mode autodiff of the closed-form position for the others.

Example:
    >>> ref = Sinusoids.sin_cos(["sin", "cos"])      # q_d = [sin t, cos t]
    >>> ref(0.0).q  # doctest: +SKIP
    Array([0., 1.], dtype=float64)
"""

from __future__ import annotations

import abc
from typing import NamedTuple, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp

from ._custom_types import Array, Vector
from ._validation import check_positive


class ReferenceSample(NamedTuple):
    """q_d(t), its first and second time derivatives."""

    q: Vector
    qd: Vector
    qdd: Vector


class AbstractReference(eqx.Module):
    """A desired trajectory; `__call__(t) -> ReferenceSample`."""

    @property
    @abc.abstractmethod
    def n_dof(self) -> int:
        """Number of joints."""

    @abc.abstractmethod
    def __call__(self, t) -> ReferenceSample:
        """The desired position, velocity and acceleration at time t."""


def _autodiff_sample(position_fn, t) -> ReferenceSample:
    """Position and its exact first two derivatives by nested forward-mode autodiff."""
    t = jnp.asarray(t, dtype=float)
    velocity_fn = lambda s: jax.jvp(position_fn, (s,), (jnp.ones_like(s),))[1]
    q, qd = jax.jvp(position_fn, (t,), (jnp.ones_like(t),))
    _, qdd = jax.jvp(velocity_fn, (t,), (jnp.ones_like(t),))
    return ReferenceSample(q, qd, qdd)


class Sinusoids(AbstractReference):
    """q_d,i(t) = offset_i + sum_k a_ik sin(w_ik t + phi_ik), derivatives analytic.

    Covers q_d = [sin t, cos t, cos t] (§4.5, §4.8) and the §3.5 multi-sines.
    """

    amplitudes: Array  # (n, K)
    frequencies: Array  # (n, K), rad/s
    phases: Array  # (n, K)
    offsets: Array  # (n,)

    def __init__(self, amplitudes, frequencies, phases=None, offsets=None):
        self.amplitudes = jnp.atleast_2d(jnp.asarray(amplitudes, dtype=float))
        self.frequencies = jnp.atleast_2d(jnp.asarray(frequencies, dtype=float))
        self.phases = (
            jnp.zeros_like(self.amplitudes)
            if phases is None
            else jnp.atleast_2d(jnp.asarray(phases, dtype=float))
        )
        n = self.amplitudes.shape[0]
        self.offsets = jnp.zeros(n) if offsets is None else jnp.asarray(offsets, dtype=float)
        if not (self.amplitudes.shape == self.frequencies.shape == self.phases.shape):
            raise ValueError(
                "Sinusoids: parameters 'amplitudes', 'frequencies', 'phases' must share one "
                f"shape (n, K), got {self.amplitudes.shape}, {self.frequencies.shape}, "
                f"{self.phases.shape}"
            )

    @classmethod
    def sin_cos(cls, kinds: Sequence[str], frequency: float = 1.0) -> "Sinusoids":
        """One unit sinusoid per joint: each entry of `kinds` is 'sin' or 'cos'."""
        for k in kinds:
            if k not in ("sin", "cos"):
                raise ValueError(f"Sinusoids.sin_cos: entries of 'kinds' must be 'sin' or 'cos', got {k!r}")
        phases = [[0.0 if k == "sin" else jnp.pi / 2] for k in kinds]
        n = len(kinds)
        return cls(jnp.ones((n, 1)), frequency * jnp.ones((n, 1)), phases)

    @property
    def n_dof(self) -> int:
        return self.amplitudes.shape[0]

    def __call__(self, t) -> ReferenceSample:
        angle = self.frequencies * t + self.phases
        s, c = jnp.sin(angle), jnp.cos(angle)
        a, w = self.amplitudes, self.frequencies
        q = self.offsets + jnp.sum(a * s, axis=-1)
        qd = jnp.sum(a * w * c, axis=-1)
        qdd = -jnp.sum(a * w**2 * s, axis=-1)
        return ReferenceSample(q, qd, qdd)


class Step(AbstractReference):
    """q_d = amplitude for t >= t_step, else 0; derivatives zero (a unit step by default)."""

    amplitude: Array
    t_step: float = eqx.field(static=True, default=0.0)

    def __init__(self, amplitude=(1.0,), t_step: float = 0.0):
        self.amplitude = jnp.atleast_1d(jnp.asarray(amplitude, dtype=float))
        self.t_step = float(t_step)

    @property
    def n_dof(self) -> int:
        return self.amplitude.shape[0]

    def __call__(self, t) -> ReferenceSample:
        q = jnp.where(t >= self.t_step, self.amplitude, jnp.zeros_like(self.amplitude))
        zero = jnp.zeros_like(self.amplitude)
        return ReferenceSample(q, zero, zero)


class Triangle(AbstractReference):
    """Symmetric triangle wave of `amplitude` and `period`, starting at 0 going up.

    qd_d is piecewise constant (+-4 a / P) and qdd_d is zero except at the corners, where it is
    a Dirac impulse that no sampled signal can carry.
    """

    amplitude: Array
    period: float = eqx.field(static=True)

    def __init__(self, amplitude, period: float):
        check_positive("Triangle", "period", period)
        self.amplitude = jnp.atleast_1d(jnp.asarray(amplitude, dtype=float))
        self.period = float(period)

    @property
    def n_dof(self) -> int:
        return self.amplitude.shape[0]

    def __call__(self, t) -> ReferenceSample:
        phase = jnp.mod(t / self.period + 0.25, 1.0)  # 0.25: start at zero, rising
        tri = 4.0 * jnp.abs(phase - 0.5) - 1.0  # in [-1, 1]
        slope = jnp.where(phase < 0.5, -4.0, 4.0) / self.period
        q = -self.amplitude * tri
        qd = -self.amplitude * slope
        return ReferenceSample(q, qd, jnp.zeros_like(q))


class SmoothedSquare(AbstractReference):
    """q_d = a tanh(sin(2 pi t / P) / eps) / tanh(1 / eps): a square wave with smooth edges."""

    amplitude: Array
    period: float = eqx.field(static=True)
    eps: float = eqx.field(static=True, default=0.1)

    def __init__(self, amplitude, period: float, eps: float = 0.1):
        check_positive("SmoothedSquare", "period", period)
        check_positive("SmoothedSquare", "eps", eps)
        self.amplitude = jnp.atleast_1d(jnp.asarray(amplitude, dtype=float))
        self.period, self.eps = float(period), float(eps)

    @property
    def n_dof(self) -> int:
        return self.amplitude.shape[0]

    def _position(self, t):
        wave = jnp.tanh(jnp.sin(2 * jnp.pi * t / self.period) / self.eps)
        return self.amplitude * wave / jnp.tanh(1.0 / self.eps)

    def __call__(self, t) -> ReferenceSample:
        return _autodiff_sample(self._position, t)


class Chirp(AbstractReference):
    """Linear chirp q_d = a sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))), f0 -> f1 Hz over T s."""

    amplitude: Array
    f0: float = eqx.field(static=True)
    f1: float = eqx.field(static=True)
    duration: float = eqx.field(static=True)

    def __init__(self, amplitude, f0: float, f1: float, duration: float):
        check_positive("Chirp", "duration", duration)
        self.amplitude = jnp.atleast_1d(jnp.asarray(amplitude, dtype=float))
        self.f0, self.f1, self.duration = float(f0), float(f1), float(duration)

    @property
    def n_dof(self) -> int:
        return self.amplitude.shape[0]

    def _position(self, t):
        rate = (self.f1 - self.f0) / self.duration
        return self.amplitude * jnp.sin(2 * jnp.pi * (self.f0 * t + 0.5 * rate * t**2))

    def __call__(self, t) -> ReferenceSample:
        return _autodiff_sample(self._position, t)


class FunctionReference(AbstractReference):
    """Any user function t -> q_d (n,); derivatives by exact forward-mode autodiff."""

    fn: object = eqx.field(static=True)
    dof: int = eqx.field(static=True)

    @property
    def n_dof(self) -> int:
        return self.dof

    def __call__(self, t) -> ReferenceSample:
        return _autodiff_sample(lambda s: jnp.asarray(self.fn(s)), t)
