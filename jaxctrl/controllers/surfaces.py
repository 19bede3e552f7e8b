"""Sliding surfaces of the thesis, as building blocks shared by every sliding-mode controller.

Each surface maps the tracking error e = q_d - q, its derivative ed and (when it has one) the
integral z = int e dt to `SurfaceTerms`:

    s        the sliding variable;
    v_eq     the equivalent-control acceleration: tau_0 = D(q) (qdd_d + v_eq) + C qd + G + F,
             the solution of s_dot = 0 on the nominal model;
    v_cross  the backstepping cross term of the corrective law (an acceleration; tau_c adds
             D(q) v_cross), zero for the plain surfaces;
    scale    the factor in front of K_w in the corrective law (1, or K_d^-1 for the PID surface).

For the surfaces of the form s = ed + g(e, int e) = qd_r - qd (all but the nonsingular terminal
one), v_eq = dg/dt = qdd_r - qdd_d: the NN variants' f(X) = D qdd_r + C qd_r + F + G (4.7).

The (1/s^T)(c) terms of (4.121), (5.71), (5.129) are read as the pseudo-inverse of the row s^T,
s (s^T s)^-1 c (reading 3, docs/thesis-readings.md), regularised as s c / (s^T s + pinv_eps); `joint_wise=True`
reads them joint by joint instead, s_i c_i / (s_i^2 + pinv_eps). Default pinv_eps = 1e-2
(the term is then bounded by |c| / (2 sqrt(eps))).
"""

from __future__ import annotations

import abc
from typing import ClassVar, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Array, Vector
from ._base import joint_gain
from .powers import abs_power_safe, sig_power

PINV_EPS = 1e-2


class SurfaceTerms(NamedTuple):
    s: Vector
    v_eq: Vector
    v_cross: Vector
    scale: Vector


def _pinv_term(s, c_joint, pinv_eps, joint_wise):
    """s (s^T s + eps)^-1 sum(c) or, joint-wise, s_i c_i / (s_i^2 + eps)."""
    if joint_wise:
        return s * c_joint / (s * s + pinv_eps)
    return s * jnp.sum(c_joint) / (jnp.sum(s * s) + pinv_eps)


class AbstractSurface(eqx.Module):
    """A sliding surface s(e, ed, z) with its equivalent-control terms."""

    uses_integral: ClassVar[bool] = False
    # whether joint i's terms depend on joint i's errors only (then `at_joint(i, n)` evaluated
    # on that joint's scalars gives entry i of the terms)
    entry_wise: ClassVar[bool] = True

    def at_joint(self, i: int, n: int) -> "AbstractSurface":
        """This surface with every gain replaced by joint i's (a scalar gain stays)."""
        return jax.tree_util.tree_map(lambda g: joint_gain(g, i, n), self)

    @abc.abstractmethod
    def __call__(self, e: Vector, ed: Vector, z) -> SurfaceTerms:
        """The surface terms at error e, its rate ed and integral z."""


class LinearSurface(AbstractSurface):
    """s = ed + lambda e (2.9); v_eq = lambda ed (2.14)."""

    lam: Array

    def __call__(self, e, ed, z):
        one = jnp.ones_like(e)
        return SurfaceTerms(ed + self.lam * e, self.lam * ed, jnp.zeros_like(e), one)


class PIDSurface(AbstractSurface):
    """s = K_p e + K_i int e + K_d ed (3.1); v_eq = K_d^-1 (K_p ed + K_i e) (3.5);
    the corrective law scales K_w by K_d^-1 (3.10)."""

    uses_integral: ClassVar[bool] = True
    Kp: Array
    Ki: Array
    Kd: Array

    def __call__(self, e, ed, z):
        s = self.Kp * e + self.Ki * z + self.Kd * ed
        v_eq = (self.Kp * ed + self.Ki * e) / self.Kd
        return SurfaceTerms(s, v_eq, jnp.zeros_like(e), 1.0 / self.Kd * jnp.ones_like(e))


class BacksteppingSurface(AbstractSurface):
    """BSMC (2.29)-(2.49): e2 = ed + lambda1 e, s = e + e2 = (1 + lambda1) e + ed;
    v_eq = (1 + lambda1) ed (2.43); cross term D e2 (2.49)."""

    lam1: Array

    def __call__(self, e, ed, z):
        e2 = ed + self.lam1 * e
        return SurfaceTerms(e + e2, (1 + self.lam1) * ed, e2, jnp.ones_like(e))


class IntegralBacksteppingSurface(AbstractSurface):
    """IBSMC (4.99)-(4.127): e2 = ed + lambda1 e + lambda2 int e, s = e + e2;
    v_eq = (1 + lambda1) ed + lambda2 e (4.119);
    cross term D (1/s^T)(e^T e2 - lambda2 e^T int e) (4.127)."""

    uses_integral: ClassVar[bool] = True
    lam1: Array
    lam2: Array
    pinv_eps: float = eqx.field(static=True, default=PINV_EPS)
    joint_wise: bool = eqx.field(static=True, default=False)

    @property
    def entry_wise(self) -> bool:  # type: ignore[override]
        return self.joint_wise  # s (s^T s)^-1 sum(c) couples the joints

    def __call__(self, e, ed, z):
        e2 = ed + self.lam1 * e + self.lam2 * z
        s = e + e2
        c = e * e2 - self.lam2 * e * z
        v_eq = (1 + self.lam1) * ed + self.lam2 * e
        return SurfaceTerms(s, v_eq, _pinv_term(s, c, self.pinv_eps, self.joint_wise),
                            jnp.ones_like(e))


class TerminalSurface(AbstractSurface):
    """Terminal sliding surfaces of TSMC, a = Omega1 / Omega2.

    form "nonsingular" (default, reading 2, docs/thesis-readings.md; Feng, Yu & Man 2002):
        s = e + sig(ed)^a / lambda,   v_eq = (lambda / a) sig(ed)^(2 - a),
    finite-time reaching for 1 < a < 2, the thesis's stated range and reaching times (§5.5).
    form "printed" (5.2), (5.7):
        s = ed + sig(e)^a / lambda,   v_eq = (a / lambda) |e|^(a - 1) ed,
    which for a > 1 converges slower than exponentially on the surface (reading 2, docs/thesis-readings.md).
    """

    lam: Array
    omega1: Array
    omega2: Array
    form: str = eqx.field(static=True, default="nonsingular")

    def __check_init__(self):
        if self.form not in ("nonsingular", "printed"):
            raise ValueError(f"TerminalSurface: parameter 'form' must be 'nonsingular' or "
                             f"'printed', got {self.form!r}")

    def __call__(self, e, ed, z):
        a = self.omega1 / self.omega2
        zero, one = jnp.zeros_like(e), jnp.ones_like(e)
        if self.form == "nonsingular":
            s = e + sig_power(ed, a) / self.lam
            v_eq = (self.lam / a) * sig_power(ed, 2.0 - a)
        else:
            s = ed + sig_power(e, a) / self.lam
            v_eq = (a / self.lam) * abs_power_safe(e, a - 1.0) * ed
        return SurfaceTerms(s, v_eq, zero, one)


class BacksteppingTerminalSurface(AbstractSurface):
    """BTSMC (5.57)-(5.76) and, with lambda3 > 0, IBTSMC (5.114)-(5.134):

        alpha1 = lambda1 e + sig(e)^a / lambda2,  alpha2 = lambda3 int e,
        e2 = ed + alpha1 + alpha2,  s = e + e2,
        v_eq = (1 + lambda1) ed + (a / lambda2) |e|^(a-1) ed + lambda3 e        (5.69), (5.127)
        cross term D (1/s^T)(e^T e2 - e^T sig(e)^a / lambda2 - lambda3 e^T int e) (5.76), (5.134)
    """

    lam1: Array
    lam2: Array
    omega1: Array
    omega2: Array
    lam3: Array = eqx.field(default=None)
    pinv_eps: float = eqx.field(static=True, default=PINV_EPS)
    joint_wise: bool = eqx.field(static=True, default=False)

    @property
    def uses_integral(self) -> bool:  # type: ignore[override]
        return self.lam3 is not None

    @property
    def entry_wise(self) -> bool:  # type: ignore[override]
        return self.joint_wise  # s (s^T s)^-1 sum(c) couples the joints

    def __call__(self, e, ed, z):
        a = self.omega1 / self.omega2
        power = sig_power(e, a)
        e2 = ed + self.lam1 * e + power / self.lam2
        v_eq = (1 + self.lam1) * ed + (a / self.lam2) * abs_power_safe(e, a - 1.0) * ed
        c = e * e2 - e * power / self.lam2
        if self.lam3 is not None:
            e2 = e2 + self.lam3 * z
            v_eq = v_eq + self.lam3 * e
            c = e * e2 - e * power / self.lam2 - self.lam3 * e * z
        s = e + e2
        return SurfaceTerms(s, v_eq, _pinv_term(s, c, self.pinv_eps, self.joint_wise),
                            jnp.ones_like(e))
