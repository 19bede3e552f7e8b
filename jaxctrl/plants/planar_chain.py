"""Planar serial chains of uniform rods, D, C, G in closed form.

`three_link_planar` is the 3-DOF planar articulated arm of §3.5 (after Lai et al. 2015):
m = 5.4, 29.5, 18.5 kg, L = 0.58, 0.5, 0.79 m, g = 9.8, friction F_i = c_i qd_i + c_i sign(qd_i)
with c = 5, 10, 15. The thesis prints no D, C, G for it; they follow from the conventions under
which (3.24) holds: uniform rods (centre of mass mid-link, l_a = L_a / 2, inertia
I_a = m_a L_a^2 / 12), relative joint angles from the horizontal, gravity in the plane of motion.

Derivation (by hand; `PlanarChainLagrangian` derives the same by autodiff, tested to 1e-12). In
the absolute link angles theta_a = q_1 + ... + q_a, with M_after(a) the mass beyond link a and
kappa_a = m_a l_a + L_a M_after(a), the kinetic energy is theta_dot^T M(theta) theta_dot / 2 with

    M_aa = I_a + m_a l_a^2 + L_a^2 M_after(a),
    M_ab = mu_ab cos(theta_a - theta_b),   mu_ab = L_min(a,b) kappa_max(a,b)   (a != b),

the potential V = g sum_a kappa_a sin theta_a, so G_theta,a = g kappa_a cos theta_a, and the
Christoffel symbols of M give C_theta = N diag(theta_dot) with N_ab = mu_ab sin(theta_a - theta_b)
(N_aa = 0), i.e. (C_theta theta_dot)_a = sum_b N_ab theta_dot_b^2. With theta = S q (S lower
triangular ones, a constant linear map) the joint-space terms are

    D = S^T M S,   C = S^T C_theta S,   G = S^T G_theta,

so D_jk = sum_{a >= j, b >= k} M_ab, and D_dot - 2C stays skew-symmetric. A two-link chain with
the §3.4 values reproduces the hand-written (3.24) exactly (tested).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from .._validation import check_positive
from ..fast_paths import kernels
from ..friction import Friction
from ._base import AbstractManipulator
from ._lagrangian import AbstractLagrangianManipulator, planar_chain_energies


class _PlanarChainParameters(AbstractManipulator):
    """An n-link planar arm of uniform rods: masses, lengths, g, friction."""

    parameter_names: ClassVar[tuple[str, ...]] = ("masses", "lengths")

    masses: Array
    lengths: Array
    g: Array
    joint_friction: Friction
    n_dof: int = eqx.field(static=True)
    name: str = eqx.field(static=True)

    def __init__(self, masses, lengths, g=9.8, friction: Friction | None = None,
                 name: str = "planar_chain"):
        self.masses = jnp.asarray(masses)
        self.lengths = jnp.asarray(lengths)
        self.g = jnp.asarray(g)
        n = self.masses.shape[0]
        self.n_dof = n
        self.name = name
        self.joint_friction = Friction.none(n) if friction is None else friction

    def __check_init__(self):
        check_positive("planar_chain", "masses", self.masses)
        check_positive("planar_chain", "lengths", self.lengths)
        if self.masses.shape != self.lengths.shape or self.masses.ndim != 1:
            raise ValueError(
                "planar_chain: parameters 'masses' and 'lengths' must be vectors of one length, "
                f"got shapes {self.masses.shape} and {self.lengths.shape}"
            )


class PlanarChain(_PlanarChainParameters):
    """An n-link planar arm of uniform rods; D, C, G in closed form (module docstring)."""

    def _link_constants(self):
        """Per link a: (kappa_a, M_aa) as lists of scalars."""
        m, L, n = self.masses, self.lengths, self.n_dof
        after = [sum((m[i] for i in range(a + 1, n)), jnp.zeros_like(m[0])) for a in range(n)]
        kappa = [0.5 * m[a] * L[a] + L[a] * after[a] for a in range(n)]
        diagonal = [m[a] * L[a] ** 2 / 3 + L[a] ** 2 * after[a] for a in range(n)]
        return kappa, diagonal

    def _relative(self, q):
        """{(a, b): (cos, sin) of theta_b - theta_a = q_{a+1} + ... + q_b} for a < b."""
        n = self.n_dof
        out = {}
        for a in range(n):
            for b in range(a + 1, n):
                angle = sum((q[j] for j in range(a + 1, b + 1)), jnp.zeros_like(q[0]))
                s, c = kernels.sincos(angle)
                out[a, b] = (c, s)
        return out

    def _absolute(self, q):
        """[theta_a] = cumulative sums of q."""
        theta = [q[0]]
        for a in range(1, self.n_dof):
            theta.append(theta[-1] + q[a])
        return theta

    def _mu(self, kappa, a, b):
        return self.lengths[min(a, b)] * kappa[max(a, b)]

    def _to_joints(self, rows, make=kernels.matrix):
        """S^T X S for a nested list X (n x n): suffix sums over both indices."""
        n = self.n_dof
        return make([[sum(rows[a][b] for a in range(j, n) for b in range(k, n))
                      for k in range(n)] for j in range(n)])

    def mass_matrix(self, q, rel=None, make=kernels.matrix):
        n = self.n_dof
        kappa, diagonal = self._link_constants()
        rel = self._relative(q) if rel is None else rel
        one = jnp.ones_like(q[0])
        rows = [[diagonal[a] * one if a == b else
                 self._mu(kappa, a, b) * rel[min(a, b), max(a, b)][0] for b in range(n)]
                for a in range(n)]
        return self._to_joints(rows, make)

    def _n_matrix(self, q, rel=None):
        """N_ab = mu_ab sin(theta_a - theta_b) as a nested list (None on the diagonal)."""
        n = self.n_dof
        kappa, _ = self._link_constants()
        rel = self._relative(q) if rel is None else rel
        # sin(theta_a - theta_b) = -sin(theta_b - theta_a)
        return [[None if a == b else
                 (-1.0 if a < b else 1.0) * self._mu(kappa, a, b) * rel[min(a, b), max(a, b)][1]
                 for b in range(n)] for a in range(n)]

    def coriolis(self, q, qd):
        n = self.n_dof
        N = self._n_matrix(q)
        w = self._absolute(qd)
        zero = jnp.zeros_like(q[0])
        rows = [[zero if a == b else N[a][b] * w[b] for b in range(n)] for a in range(n)]
        return self._to_joints(rows)

    def coriolis_torque(self, q, qd, rel=None):
        n = self.n_dof
        N = self._n_matrix(q, rel)
        w = self._absolute(qd)
        h = [sum((N[a][b] * w[b] ** 2 for b in range(n) if b != a), jnp.zeros_like(q[0]))
             for a in range(n)]
        return kernels.vector([sum(h[a] for a in range(j, n)) for j in range(n)])

    def gravity(self, q):
        n = self.n_dof
        kappa, _ = self._link_constants()
        theta = self._absolute(q)
        g_theta = [self.g * kappa[a] * kernels.cos(theta[a]) for a in range(n)]
        return kernels.vector([sum(g_theta[a] for a in range(j, n)) for j in range(n)])

    def terms(self, q, qd):
        """D, C qd, G, F with one sin/cos reduction per relative angle, D as entries."""
        rel = self._relative(q)
        return (self.mass_matrix(q, rel, make=kernels.entries), self.coriolis_torque(q, qd, rel),
                self.gravity(q), self.friction(qd))

    def potential_energy(self, q):
        kappa, _ = self._link_constants()
        theta = self._absolute(q)
        return self.g * sum(kappa[a] * kernels.sin(theta[a]) for a in range(self.n_dof))

    def lagrangian_reference(self) -> "PlanarChainLagrangian":
        """The same arm with D, C, G derived by the autodiff Lagrangian builder."""
        return PlanarChainLagrangian(self.masses, self.lengths, self.g, self.joint_friction,
                                     name=self.name + "_lagrangian")


class PlanarChainLagrangian(_PlanarChainParameters, AbstractLagrangianManipulator):
    """`PlanarChain` from its energies by autodiff: the reference its closed forms are tested
    against."""

    def _energies(self, q, qd):
        com_fractions = 0.5 * jnp.ones_like(self.lengths)
        inertias = self.masses * self.lengths**2 / 12
        return planar_chain_energies(
            self.masses, self.lengths, com_fractions, inertias, self.g, q, qd
        )

    def lagrangian_kinetic_energy(self, q, qd):
        return self._energies(q, qd)[0]

    def potential_energy(self, q):
        return self._energies(q, jnp.zeros_like(q))[1]
