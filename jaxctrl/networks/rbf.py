"""Gaussian radial-basis-function layer, Eq. (4.2).

    sigma_i(X) = exp(-||X - C_i||^2 / (2 b_i^2)),   i = 1..m

The network output is W^T sigma(X) (4.1) with the weights W (m, n) held *outside* the layer, as
controller state adapted by W_dot = B sigma(X) s^T (4.10): the layer is the fixed basis.

The thesis gives no centres, widths or neuron count (reading 7, docs/thesis-readings.md). `RBFLayer.diagonal_grid`
places m centres on the diagonal C_i = c_i (1, ..., 1), c_i evenly spaced in [lo, hi]: the
inputs X = [qdd_d, qd_d, q_d, qd, q] of the thesis's references (unit sinusoids) stay in about
[-1.5, 1.5] per component, and a full grid is impossible in 15 dimensions (7^15 neurons). The
default width b_i = sqrt(d) makes ||X - C_i||^2 / (2 b^2) half the *mean* squared distance per
input, so no neuron's activation vanishes over the operating range.

`centres` is (m, d), or (m, 1) for centres whose coordinates are all equal (the diagonal grid
stores its m levels only; X - C_i broadcasts).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from .._validation import check_positive


class RBFLayer(eqx.Module):
    """sigma(X) of Eq. (4.2); centres (m, d) (or (m, 1): equal coordinates), widths (m,)."""

    centres: Array
    widths: Array
    input_dim: int = eqx.field(static=True, default=None)

    def __post_init__(self):
        if self.input_dim is None and getattr(self.centres, "ndim", 0) == 2:
            object.__setattr__(self, "input_dim", int(self.centres.shape[1]))

    def __check_init__(self):
        check_positive("RBFLayer", "widths", self.widths)
        if self.centres.ndim != 2 or self.widths.shape != self.centres.shape[:1]:
            raise ValueError("RBFLayer: parameters 'centres' (m, d) and 'widths' (m,) do not match, "
                             f"got {self.centres.shape} and {self.widths.shape}")
        if self.centres.shape[1] not in (1, self.input_dim):
            raise ValueError(f"RBFLayer: parameter 'centres' must have {self.input_dim} columns "
                             f"(or 1: equal coordinates), got {self.centres.shape}")

    @classmethod
    def diagonal_grid(cls, dim: int, m: int = 7, lo: float = -1.5, hi: float = 1.5,
                      width: float | None = None) -> "RBFLayer":
        """m centres on the diagonal of [lo, hi]^dim with a common width (default sqrt(dim))."""
        if m < 2:
            raise ValueError(f"RBFLayer.diagonal_grid: parameter 'm' must be >= 2, got {m}")
        centres = jnp.linspace(lo, hi, m)[:, None]  # (m, 1): centre i is c_i (1, ..., 1)
        b = jnp.sqrt(float(dim)) if width is None else width
        return cls(centres=centres, widths=jnp.full((m,), b, dtype=centres.dtype), input_dim=dim)

    @property
    def n_neurons(self) -> int:
        return self.centres.shape[0]

    def __call__(self, x):
        d2 = jnp.sum((x[None, :] - self.centres) ** 2, axis=-1)
        return jnp.exp(-d2 / (2 * self.widths**2))


def check_initial_weights(owner: str, weights, layer: RBFLayer):
    """`initial_weights` is None or a float array of n_neurons rows (W(0) of W^T sigma)."""
    if weights is None:
        return
    shape = getattr(weights, "shape", None)
    if shape is None or len(shape) != 2 or shape[0] != layer.n_neurons:
        raise ValueError(f"{owner}: parameter 'initial_weights' must be None or an array of shape "
                         f"(n_neurons, n_dof) = ({layer.n_neurons}, n), got "
                         f"{shape if shape is not None else type(weights).__name__}")


def initial_weights(owner: str, weights, layer: RBFLayer, n: int, dtype):
    """W(0): zeros (m, n), or the given (m, n) array in `dtype`."""
    if weights is None:
        return jnp.zeros((layer.n_neurons, n), dtype=dtype)
    if weights.shape[1] != n:
        raise ValueError(f"{owner}: parameter 'initial_weights' has {weights.shape[1]} columns, "
                         f"the scenario has {n} joints")
    return jnp.asarray(weights, dtype=dtype)
