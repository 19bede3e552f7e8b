"""Joint friction: viscous plus Coulomb, with a smooth variant for gradient work.

    F_i(qd_i) = c_v,i qd_i + c_c,i sign(qd_i)                (thesis §3.5, §4.5)
    F_i(qd_i) = c_v,i qd_i + c_c,i tanh(qd_i / eps)          (smooth, eps > 0)

The sign form is the thesis's; its derivative at qd = 0 is a Dirac impulse, so gradients of a
cost through it ignore the Coulomb term. The tanh form (``smooth_eps``) is differentiable and
tends to the sign form as eps -> 0.
"""

from __future__ import annotations

from typing import Optional

import equinox as eqx
import jax.numpy as jnp

from ._custom_types import Array, Vector
from ._validation import check_nonnegative, check_positive


class Friction(eqx.Module):
    """Viscous + Coulomb joint friction F(qd) (per joint).

    Example:
        >>> f = Friction(viscous=[20.0, 4.0, 4.0], coulomb=[0.8, 0.16, 0.16])
        >>> f(jnp.array([1.0, -1.0, 0.0]))  # doctest: +SKIP
        Array([20.8, -4.16, 0.], dtype=float64)
    """

    viscous: Array = eqx.field(converter=jnp.asarray)
    coulomb: Array = eqx.field(converter=jnp.asarray)
    smooth_eps: Optional[float] = eqx.field(static=True, default=None)

    def __check_init__(self):
        check_nonnegative("Friction", "viscous", self.viscous)
        check_nonnegative("Friction", "coulomb", self.coulomb)
        if self.smooth_eps is not None:
            check_positive("Friction", "smooth_eps", self.smooth_eps)

    @classmethod
    def none(cls, n_dof: int) -> "Friction":
        """Frictionless joints."""
        return cls(viscous=jnp.zeros(n_dof), coulomb=jnp.zeros(n_dof))

    def smoothed(self, eps: float = 1e-2) -> "Friction":
        """The same friction with sign(qd) replaced by tanh(qd / eps)."""
        return Friction(self.viscous, self.coulomb, smooth_eps=eps)

    def __call__(self, qd: Vector) -> Vector:
        if self.smooth_eps is None:
            switch = jnp.sign(qd)
        else:
            switch = jnp.tanh(qd / self.smooth_eps)
        return self.viscous * qd + self.coulomb * switch
