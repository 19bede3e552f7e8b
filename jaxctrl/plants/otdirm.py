"""The 3-DOF overhead transmission line de-icing robot manipulator (OTDIRM), §4.2 and §4.5.

Two models (docs/thesis-readings.md, reading 1 and "The OTDIRM"):

`Otdirm`: the Lagrangian-consistent model that fits most printed entries of (4.58).
Joint 1 revolute about the vertical axis, link 1 a horizontal offset L1 (a uniform rod turning
about its end, I1 = m1 L1^2 / 3); joint 2 revolute about a horizontal axis at its end, pitching
link 2 (length L2, mass m2 lumped at a = L2 / 2); joint 3 prismatic along the vertical at the tip
of link 2, carrying m3 (q3 in metres). Positions

    p2 = (r2 c1, r2 s1, a s2),             r2 = L1 + a c2
    p3 = (r3 c1, r3 s1, L2 s2 + q3),       r3 = L1 + L2 c2

gravity along -z, so |p2_dot|^2 = r2^2 qd1^2 + a^2 qd2^2 and
|p3_dot|^2 = r3^2 qd1^2 + L2^2 qd2^2 + 2 L2 c2 qd2 qd3 + qd3^2. In closed form (derived by
hand from these energies; `OtdirmLagrangian` derives the same by autodiff, tested to 1e-12):

    D11 = I1 + m2 r2^2 + m3 r3^2,   D22 = m2 a^2 + m3 L2^2,   D23 = D32 = m3 L2 c2,   D33 = m3,
    D12 = D13 = 0;
    with beta = -dD11/dq2 / 2 = s2 (m2 a r2 + m3 L2 r3) and gamma = -dD23/dq2 = m3 L2 s2, the
    Christoffel symbols give (only D11 and D23 depend on q, and only on q2)
    C = [[-beta qd2, -beta qd1, 0], [beta qd1, 0, 0], [0, -gamma qd2, 0]],
    C qd = [-2 beta qd1 qd2, beta qd1^2, -gamma qd2^2];
    V = g (m2 a s2 + m3 (L2 s2 + q3)),   G = [0, g c2 (m2 a + m3 L2), g m3].

`OtdirmPublished`: (4.58) exactly as printed, with the undefined `L` in D11 read as L2. It is
*not* a valid Euler-Lagrange model: D11 depends on q1, and D_dot - 2C is not skew-symmetric
(C12 = 0, no centrifugal qd1^2 term on joint 2). It fails the SPD/skew/energy tests by design
and is kept for side-by-side comparison with the thesis.

Parameters (Table 4.8.1): m = 3, 2, 2.5 kg, L1 = 0.14, L2 = 0.32 m, g = 9.81; friction
F = [20 qd1 + 0.8 sign(qd1), 4 qd2 + 0.16 sign(qd2), 4 qd3 + 0.16 sign(qd3)] (§4.5).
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
from ._lagrangian import AbstractLagrangianManipulator, point_mass_kinetic


class _OtdirmParameters(AbstractManipulator):
    """The OTDIRM's parameters (Table 4.8.1), shared by both readings of (4.58)."""

    m1: Array = eqx.field(converter=jnp.asarray)
    m2: Array = eqx.field(converter=jnp.asarray)
    m3: Array = eqx.field(converter=jnp.asarray)
    L1: Array = eqx.field(converter=jnp.asarray)
    L2: Array = eqx.field(converter=jnp.asarray)
    g: Array = eqx.field(converter=jnp.asarray)
    joint_friction: Friction
    name: eqx.AbstractVar[str]

    def __check_init__(self):
        for name in ("m1", "m2", "m3", "L1", "L2"):
            check_positive(self.name, name, getattr(self, name))


class Otdirm(_OtdirmParameters):
    """Lagrangian-consistent OTDIRM (reading 1 of Eq. 4.58, docs/thesis-readings.md), D, C, G in closed form."""

    n_dof: ClassVar[int] = 3
    parameter_names: ClassVar[tuple[str, ...]] = ("m1", "m2", "m3", "L1", "L2")
    name: str = eqx.field(static=True, default="otdirm")

    def _radii(self, c2):
        a = 0.5 * self.L2
        return a, self.L1 + a * c2, self.L1 + self.L2 * c2

    def _beta_gamma(self, s2, c2):
        a, r2, r3 = self._radii(c2)
        return s2 * (self.m2 * a * r2 + self.m3 * self.L2 * r3), self.m3 * self.L2 * s2

    def _mass_rows(self, c2):
        a, r2, r3 = self._radii(c2)
        d11 = self.m1 * self.L1**2 / 3 + self.m2 * r2**2 + self.m3 * r3**2
        d22 = (self.m2 * a**2 + self.m3 * self.L2**2) * jnp.ones_like(c2)
        d23 = self.m3 * self.L2 * c2
        d33 = self.m3 * jnp.ones_like(c2)
        zero = jnp.zeros_like(c2)
        return [[d11, zero, zero], [zero, d22, d23], [zero, d23, d33]]

    def _coriolis_torque_entries(self, s2, c2, qd):
        beta, gamma = self._beta_gamma(s2, c2)
        return [-2 * beta * qd[0] * qd[1], beta * qd[0] ** 2, -gamma * qd[1] ** 2]

    def _gravity_entries(self, c2):
        a = 0.5 * self.L2
        return [jnp.zeros_like(c2), self.g * c2 * (self.m2 * a + self.m3 * self.L2),
                self.g * self.m3 * jnp.ones_like(c2)]

    def mass_matrix(self, q):
        return kernels.matrix(self._mass_rows(kernels.cos(q[1])))

    def coriolis(self, q, qd):
        beta, gamma = self._beta_gamma(*kernels.sincos(q[1]))
        zero = jnp.zeros_like(beta)
        return kernels.matrix([[-beta * qd[1], -beta * qd[0], zero],
                               [beta * qd[0], zero, zero],
                               [zero, -gamma * qd[1], zero]])

    def coriolis_torque(self, q, qd):
        return kernels.vector(self._coriolis_torque_entries(*kernels.sincos(q[1]), qd))

    def gravity(self, q):
        return kernels.vector(self._gravity_entries(kernels.cos(q[1])))

    def terms(self, q, qd):
        """D, C qd, G, F with one sin/cos reduction (everything depends on q2 only)."""
        s2, c2 = kernels.sincos(q[1])
        return (kernels.entries(self._mass_rows(c2)),
                kernels.vector(self._coriolis_torque_entries(s2, c2, qd)),
                kernels.vector(self._gravity_entries(c2)), self.friction(qd))

    def potential_energy(self, q):
        s2 = kernels.sin(q[1])
        return self.g * (self.m2 * 0.5 * self.L2 * s2 + self.m3 * (self.L2 * s2 + q[2]))

    def lagrangian_reference(self) -> "OtdirmLagrangian":
        """The same arm with D, C, G derived by the autodiff Lagrangian builder."""
        return OtdirmLagrangian(m1=self.m1, m2=self.m2, m3=self.m3, L1=self.L1, L2=self.L2,
                                g=self.g, joint_friction=self.joint_friction)


class OtdirmLagrangian(AbstractLagrangianManipulator, _OtdirmParameters):
    """`Otdirm` from its energies by autodiff: the reference its closed forms are tested
    against (slower: it differentiates twice per evaluation)."""

    n_dof: ClassVar[int] = 3
    parameter_names: ClassVar[tuple[str, ...]] = ("m1", "m2", "m3", "L1", "L2")
    name: str = eqx.field(static=True, default="otdirm_lagrangian")

    def _p2(self, q):
        r2 = self.L1 + 0.5 * self.L2 * jnp.cos(q[1])
        return jnp.stack([r2 * jnp.cos(q[0]), r2 * jnp.sin(q[0]), 0.5 * self.L2 * jnp.sin(q[1])])

    def _p3(self, q):
        r3 = self.L1 + self.L2 * jnp.cos(q[1])
        return jnp.stack([r3 * jnp.cos(q[0]), r3 * jnp.sin(q[0]), self.L2 * jnp.sin(q[1]) + q[2]])

    def lagrangian_kinetic_energy(self, q, qd):
        inertia1 = self.m1 * self.L1**2 / 3
        return (
            0.5 * inertia1 * qd[0] ** 2
            + point_mass_kinetic(self.m2, self._p2, q, qd)
            + point_mass_kinetic(self.m3, self._p3, q, qd)
        )

    def potential_energy(self, q):
        return self.g * (self.m2 * self._p2(q)[2] + self.m3 * self._p3(q)[2])


class OtdirmPublished(_OtdirmParameters):
    """OTDIRM (4.58) as printed (undefined `L` read as L2); fails the SPD/skew tests."""

    n_dof: ClassVar[int] = 3
    parameter_names: ClassVar[tuple[str, ...]] = ("m1", "m2", "m3", "L1", "L2")
    name: str = eqx.field(static=True, default="otdirm_published")

    def mass_matrix(self, q):
        m1, m2, m3, L1, L2 = self.m1, self.m2, self.m3, self.L1, self.L2
        c1, s1, c2 = kernels.cos(q[0]), kernels.sin(q[0]), kernels.cos(q[1])
        L = L2  # the printed D11 uses an undefined L
        d11 = (
            9 / 4 * m1 * L1
            + m2 * (0.25 * c2 * L2 + L1**2 + L1 * L2 * (c1**2 - s1**2))
            + m3 * (c2 * L - L2**2 + L2**2 + 2 * c2 * L1 * L2)
        )
        d22 = (0.25 * m2 * L2**2 + m3 * L2**2 + 4 / 3 * m1 * L1**2) * jnp.ones_like(c2)
        d23 = m3 * c2 * L2
        d33 = m3 * jnp.ones_like(c2)
        z = jnp.zeros_like(c2)
        return kernels.matrix([[d11, z, z], [z, d22, d23], [z, d23, d33]])

    def coriolis(self, q, qd):
        m2, m3, L1, L2 = self.m2, self.m3, self.L1, self.L2
        c1, s1, c2, s2 = kernels.cos(q[0]), kernels.sin(q[0]), kernels.cos(q[1]), kernels.sin(q[1])
        c11 = -8 * m2 * L1 * L2 * c1 * s1 * qd[0] - (
            0.5 * m2 * L2**2 * c2 * s2 + 2 * m3 * (L1 * L2 * s2 + L2**2 * c2 * s2)
        ) * qd[1]
        c22 = -m3 * L2 * s2 * qd[2]
        c23 = -2 * m3 * L2 * s2 * qd[1]
        c32 = -m3 * L2 * s2 * qd[1]
        z = jnp.zeros_like(c11)
        return kernels.matrix([[c11, z, z], [z, c22, c23], [z, c32, z]])

    def gravity(self, q):
        m2, m3, L1, L2, g = self.m2, self.m3, self.L1, self.L2, self.g
        c1, s1, c2, s2 = kernels.cos(q[0]), kernels.sin(q[0]), kernels.cos(q[1]), kernels.sin(q[1])
        g1 = (0.5 * c1 * c2 * L2 + c1 * L1) * m2 * g
        g2 = (-0.5 * s1 * s2 * L2 * m2 + c2 * L2 * m3) * g
        g3 = m3 * g * jnp.ones_like(c1)
        return kernels.vector([g1, g2, g3])
