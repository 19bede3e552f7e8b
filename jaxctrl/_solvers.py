"""ODE solvers by name, all diffrax solvers.

diffrax ships no classical fourth-order Runge-Kutta method, so `RK4` defines its Butcher tableau
(Kutta 1901) on diffrax's `AbstractERK`; diffrax performs the stepping. It has no embedded
error estimate (b_error = 0) and is for fixed steps only.
"""

from __future__ import annotations

from typing import Callable, ClassVar

import diffrax
import numpy as np

_rk4_tableau = diffrax.ButcherTableau(
    c=np.array([0.5, 0.5, 1.0]),
    b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    b_error=np.zeros(4),
    a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
)


class RK4(diffrax.AbstractERK):
    """The classical 4th-order Runge-Kutta method (4 stages, fixed step only)."""

    tableau: ClassVar[diffrax.ButcherTableau] = _rk4_tableau
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = (
        diffrax.ThirdOrderHermitePolynomialInterpolation.from_k
    )

    def order(self, terms):
        return 4


FIXED_STEP = {
    "euler": diffrax.Euler,
    "heun": diffrax.Heun,
    "midpoint": diffrax.Midpoint,
    "ralston": diffrax.Ralston,
    "rk4": RK4,
}
ADAPTIVE = {
    "bosh3": diffrax.Bosh3,
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
}
SOLVERS = {**FIXED_STEP, **ADAPTIVE}


def solver_names() -> list[str]:
    return list(SOLVERS)


def make_solver(name: str, autodiff: str = "reverse"):
    """Solver `name`. diffrax loops over Runge-Kutta stages with a checkpointed while loop,
    which reverse mode needs and forward mode (jax.jvp, jax.jacfwd) cannot go through;
    `autodiff="forward"` selects a plain `lax.while_loop` over the stages instead (same
    numbers, no reverse mode)."""
    cls = SOLVERS[name]
    if autodiff == "forward" and issubclass(cls, diffrax.AbstractRungeKutta):
        return cls(scan_kind="lax")
    return cls()
