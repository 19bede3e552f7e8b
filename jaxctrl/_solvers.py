"""ODE solvers by name, all diffrax solvers.

Fixed-step solvers: diffrax's explicit Runge-Kutta tableaus (Heun, Midpoint, Ralston; the
classical RK4 tableau of Kutta 1901, which diffrax does not ship, defined here as a
`diffrax.ButcherTableau`) evaluated by `UnrolledERK`, a `diffrax.AbstractSolver` whose stages
are laid out at trace time, and diffrax's own `Euler`.

Why not diffrax's `AbstractERK` for them: it evaluates the stages in a `while_loop` over a
stage buffer (checkpointed, for reverse mode), which XLA cannot fuse across. On the CPU, for
the small vector fields of manipulator control vmapped over a swarm, that loop costs more than
the vector field itself: measured on the development machine (2-DOF arm, PIDSMCB, 4096
particles) 800 ns per particle-step against 375-520 ns for the same tableau unrolled, and
9 us against 0.8 us per step of pure overhead at 30 particles (`benchmarks/solver_overhead.py`).
The unrolled stages are plain JAX code, so forward and reverse mode both work. Unrolling is
chosen for small vector fields only (`make_solver`): for large ones it multiplies compile time
for little gain. "rk4_erk" keeps the tableau on diffrax's `AbstractERK` (the same numbers to
rounding; tested), "rk4_unrolled" always unrolls.

Adaptive solvers (Tsit5, Dopri5, Dopri8, Bosh3) are diffrax's, with their embedded error
estimates.
"""

from __future__ import annotations

from typing import Callable, ClassVar

import diffrax
import equinox as eqx
import jax
import numpy as np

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


def _axpy_sum(y0, pairs):
    """y0 + sum_i w_i k_i over pytrees, skipping zero weights (known at trace time)."""
    pairs = [(w, k) for w, k in pairs if w != 0.0]
    if not pairs:
        return y0

    def combine(y, *ks):
        acc = y
        for (w, _), k in zip(pairs, ks):
            acc = acc + w * k
        return acc

    return jax.tree_util.tree_map(combine, y0, *[k for _, k in pairs])


def _tie_to_last_stage(y1, k_last):
    """y1 + 0 * (the sum of the last stage's same-shaped leaves), leaf by leaf: the same values
    while the last stage is finite; a non-finite entry of it makes the aligned entries of those
    leaves non-finite too, so a diverged step still reads as diverged.

    Why: a leaf whose update does not need the last stage (the PID integral state) is updated
    early, and the last stage's fused loop is then the last reader of that leaf's copy of the
    loop state. XLA gives the loop's output that copy's buffer, and the loop's LLVM code, whose
    run-time check finds its output overlapping an input, takes its scalar path. Tying every
    leaf's update to the last stage makes the update the last reader. Measured on the 2-DOF arm
    (PIDSMCB, 4096 particles, 2 devices): that loop 84 -> 23 us per step in XLA's per-thunk
    profile, the step 575 -> 515 us, throughput +7 % (median of 3 interleaved runs).
    """
    last = jax.tree_util.tree_leaves(k_last)

    def tie(leaf):
        same = [k for k in last if k.shape == leaf.shape and k.dtype == leaf.dtype]
        return leaf + 0.0 * sum(same) if same else leaf

    return jax.tree_util.tree_map(tie, y1)


class UnrolledERK(diffrax.AbstractSolver):
    """An explicit Runge-Kutta method (a diffrax `ButcherTableau`) with unrolled stages.

        k_i = h f(t0 + c_i h, y0 + sum_{j<i} a_ij k_j),   y1 = y0 + sum_i b_i k_i

    The coefficients are static Python floats, so zero entries cost nothing and XLA fuses the
    whole step. Fixed steps only (no error estimate); dense output is linear within a step.
    """

    c: tuple = eqx.field(static=True)
    a_lower: tuple = eqx.field(static=True)
    b_sol: tuple = eqx.field(static=True)
    method_order: int = eqx.field(static=True)
    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = (
        diffrax.LocalLinearInterpolation
    )

    @classmethod
    def from_tableau(cls, tableau: diffrax.ButcherTableau, order: int) -> "UnrolledERK":
        if tableau.implicit or tableau.c1 != 0.0:
            raise ValueError("UnrolledERK: parameter 'tableau' must be explicit with c1 = 0")
        return cls(c=tuple(float(x) for x in tableau.c),
                   a_lower=tuple(tuple(float(x) for x in row) for row in tableau.a_lower),
                   b_sol=tuple(float(x) for x in tableau.b_sol), method_order=int(order))

    def order(self, terms):
        return self.method_order

    def init(self, terms, t0, t1, y0, args):
        return None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del solver_state, made_jump
        h = t1 - t0
        control = terms.contr(t0, t1)
        ks = [terms.vf_prod(t0, y0, args, control)]
        for c_i, row in zip(self.c, self.a_lower):
            y_i = _axpy_sum(y0, list(zip(row, ks)))
            ks.append(terms.vf_prod(t0 + c_i * h, y_i, args, control))
        y1 = _tie_to_last_stage(_axpy_sum(y0, list(zip(self.b_sol, ks))), ks[-1])
        return y1, None, dict(y0=y0, y1=y1), None, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)


def _unrolled(tableau, order):
    return lambda: UnrolledERK.from_tableau(tableau, order)


# Unrolling multiplies the compiled step by the number of stages, so it pays where the vector
# field is small (the 2-DOF arms: ~300 jaxpr equations, stage loop ~2x slower per step) and
# costs compile time where it is large (the autodiff-Lagrangian 3-DOF arms: 1400-5100
# equations, compile 3-4x longer for a few per cent at run time).
UNROLL_MAX_EQNS = 1000

# name: (unrolled form, diffrax's stage-loop form)
_TABLEAU_SOLVERS = {
    "heun": (_unrolled(diffrax.Heun.tableau, 2), diffrax.Heun),
    "midpoint": (_unrolled(diffrax.Midpoint.tableau, 2), diffrax.Midpoint),
    "ralston": (_unrolled(diffrax.Ralston.tableau, 2), diffrax.Ralston),
    "rk4": (_unrolled(_rk4_tableau, 4), RK4),
}
FIXED_STEP = {
    "euler": (diffrax.Euler, diffrax.Euler),
    **_TABLEAU_SOLVERS,
    "rk4_unrolled": (_unrolled(_rk4_tableau, 4),) * 2,
    "rk4_erk": (RK4, RK4),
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


def make_solver(name: str, autodiff: str = "reverse", vector_field_eqns: int = 0):
    """Solver `name` for a vector field of `vector_field_eqns` jaxpr equations.

    "heun", "midpoint", "ralston", "rk4": stages unrolled (`UnrolledERK`) when the vector field
    has at most `UNROLL_MAX_EQNS` equations, else diffrax's `AbstractERK` stage loop (the same
    numbers to rounding); "rk4_unrolled" and "rk4_erk" force one form. diffrax's stage loop
    (and the adaptive solvers') is a checkpointed while loop, which reverse mode needs and
    forward mode (jax.jvp, jax.jacfwd) cannot go through; `autodiff="forward"` selects a plain
    `lax.while_loop` over the stages for them (no reverse mode then). The unrolled form
    supports both modes either way.
    """
    if name in FIXED_STEP:
        unrolled, looped = FIXED_STEP[name]
        cls = unrolled if vector_field_eqns <= UNROLL_MAX_EQNS else looped
    else:
        cls = ADAPTIVE[name]
    if autodiff == "forward" and isinstance(cls, type) and issubclass(cls, diffrax.AbstractRungeKutta):
        return cls(scan_kind="lax")
    return cls()
