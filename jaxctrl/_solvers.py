"""ODE solvers by name, all diffrax solvers.

Fixed-step solvers: diffrax's explicit Runge-Kutta tableaus (Heun, Midpoint, Ralston; the
classical RK4 tableau of Kutta 1901, which diffrax does not ship, defined here as a
`diffrax.ButcherTableau`) and diffrax's own `Euler`. With the fast path "unrolled_stages" on
(`jaxctrl.fast_paths`), their stages are laid out at trace time
(`jaxctrl.fast_paths.unrolled_erk.UnrolledERK`); otherwise diffrax's `AbstractERK` evaluates
them in its stage loop. "rk4_erk" always keeps the stage loop, "rk4_unrolled" always unrolls.
`simulate` also takes any diffrax solver object as it is (`solver=diffrax.Heun()`).

Adaptive solvers (Tsit5, Dopri5, Dopri8, Bosh3) are diffrax's, with their embedded error
estimates.
"""

from __future__ import annotations

from typing import Callable, ClassVar

import diffrax
import numpy as np

from .fast_paths import FastPaths
from .fast_paths.unrolled_erk import UnrolledERK

_rk4_tableau = diffrax.ButcherTableau(
    c=np.array([0.5, 0.5, 1.0]),
    b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    b_error=np.zeros(4),
    a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
)


class RK4(diffrax.AbstractERK):
    """The classical 4th-order Runge-Kutta method on diffrax's `AbstractERK` (stage loop)."""

    tableau: ClassVar[diffrax.ButcherTableau] = _rk4_tableau
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = (
        diffrax.ThirdOrderHermitePolynomialInterpolation.from_k
    )

    def order(self, terms):
        return 4


# name: (tableau and order for the unrolled form, diffrax's stage-loop class)
_TABLEAU_SOLVERS = {
    "heun": ((diffrax.Heun.tableau, 2), diffrax.Heun),
    "midpoint": ((diffrax.Midpoint.tableau, 2), diffrax.Midpoint),
    "ralston": ((diffrax.Ralston.tableau, 2), diffrax.Ralston),
    "rk4": ((_rk4_tableau, 4), RK4),
}
FIXED_STEP = ("euler", *_TABLEAU_SOLVERS, "rk4_unrolled", "rk4_erk")
ADAPTIVE = {
    "bosh3": diffrax.Bosh3,
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
}
SOLVERS = (*FIXED_STEP, *ADAPTIVE)


def solver_names() -> list[str]:
    return list(SOLVERS)


def is_adaptive(solver) -> bool:
    """Whether a solver runs with a step-size controller by default: the adaptive names. A
    diffrax solver object takes fixed steps unless `simulate` is given a
    `stepsize_controller` (diffrax's own default, `ConstantStepSize`)."""
    return isinstance(solver, str) and solver in ADAPTIVE


def make_solver(name, autodiff: str = "reverse", fast_paths: FastPaths = FastPaths()):
    """The diffrax solver for `name` (a diffrax solver object is returned as it is).

    "heun", "midpoint", "ralston", "rk4": stages unrolled (`UnrolledERK`) when the fast path
    "unrolled_stages" is on, else diffrax's `AbstractERK` stage loop (the same numbers to
    rounding); "rk4_unrolled" and "rk4_erk" force one form. diffrax's stage loop (and the
    adaptive solvers') is a checkpointed while loop, which reverse mode needs and forward mode
    (jax.jvp, jax.jacfwd) cannot go through; `autodiff="forward"` selects a plain
    `lax.while_loop` over the stages for them (no reverse mode then). The unrolled form
    supports both modes either way.
    """
    if not isinstance(name, str):
        return name
    tie = fast_paths.tie_last_stage
    if name == "euler":
        return diffrax.Euler()
    if name == "rk4_unrolled":
        return UnrolledERK.from_tableau(_rk4_tableau, 4, tie)
    if name in _TABLEAU_SOLVERS:
        (tableau, order), looped = _TABLEAU_SOLVERS[name]
        if fast_paths.unrolled_stages:
            return UnrolledERK.from_tableau(tableau, order, tie)
        cls = looped
    else:
        cls = RK4 if name == "rk4_erk" else ADAPTIVE[name]
    if autodiff == "forward":
        return cls(scan_kind="lax")
    return cls()
