"""The rigid 2-DOF arm of Eq. (3.24) (Mittal & Nagrath 2003), hand-written.

Uniform links (centre of mass mid-link, inertia m L^2 / 12), relative joint angles measured
from the horizontal, gravity in the plane of motion:

    D11 = (m1/3 + m2) L1^2 + m2 L2^2 / 3 + m2 L1 L2 cos q2
    D12 = D21 = m2 (L2^2 / 3 + L1 L2 cos q2 / 2),   D22 = m2 L2^2 / 3
    C qd = [-m2 L1 L2 s2 (qd1 + qd2/2) qd2,  m2 L1 L2 s2 qd1^2 / 2]
    G1 = ((m1/2 + m2) L1 c1 + m2 L2 c12 / 2) g,     G2 = m2 L2 c12 g / 2

C is written in the factorisation with D_dot - 2C skew-symmetric,
C = h [[-qd2, -(qd1 + qd2)], [qd1, 0]] with h = m2 L1 L2 s2 / 2, which gives the printed torque.
Parameters: §3.4 (m = 10, 10 kg, L = 0.5, 0.5 m, g = 9.8, no friction) for `two_link`;
§4.8.2 (m = 0.484, 0.310 kg, L = 0.22, 0.328 m, friction 0.2/0.4 viscous and 0.12/0.16 Coulomb)
for `two_link_lab`.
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


class TwoLink(AbstractManipulator):
    """The 2-DOF arm of Eq. (3.24)."""

    n_dof: ClassVar[int] = 2
    parameter_names: ClassVar[tuple[str, ...]] = ("m1", "m2", "L1", "L2")

    m1: Array = eqx.field(converter=jnp.asarray)
    m2: Array = eqx.field(converter=jnp.asarray)
    L1: Array = eqx.field(converter=jnp.asarray)
    L2: Array = eqx.field(converter=jnp.asarray)
    g: Array = eqx.field(converter=jnp.asarray)
    joint_friction: Friction
    name: str = eqx.field(static=True, default="two_link")

    def __check_init__(self):
        for name in ("m1", "m2", "L1", "L2"):
            check_positive("two_link", name, getattr(self, name))

    def _mass_rows(self, c2):
        m1, m2, L1, L2 = self.m1, self.m2, self.L1, self.L2
        d11 = (m1 / 3 + m2) * L1**2 + m2 * L2**2 / 3 + m2 * L1 * L2 * c2
        d12 = m2 * (L2**2 / 3 + 0.5 * L1 * L2 * c2)
        d22 = m2 * L2**2 / 3 * jnp.ones_like(c2)
        return [[d11, d12], [d12, d22]]

    def _coriolis_factor(self, s2):
        return 0.5 * self.m2 * self.L1 * self.L2 * s2

    def _gravity_entries(self, c1, c12):
        m1, m2, L1, L2, g = self.m1, self.m2, self.L1, self.L2, self.g
        g2 = 0.5 * m2 * L2 * c12 * g
        return [((0.5 * m1 + m2) * L1 * c1) * g + g2, g2]

    def mass_matrix(self, q):
        return kernels.matrix(self._mass_rows(kernels.cos(q[1])))

    def coriolis(self, q, qd):
        h = self._coriolis_factor(kernels.sin(q[1]))
        zero = jnp.zeros_like(h)
        return kernels.matrix([[-h * qd[1], -h * (qd[0] + qd[1])], [h * qd[0], zero]])

    def coriolis_torque(self, q, qd):
        h = self._coriolis_factor(kernels.sin(q[1]))
        return kernels.vector([-h * qd[1] * (2 * qd[0] + qd[1]), h * qd[0] ** 2])

    def gravity(self, q):
        return kernels.vector(self._gravity_entries(kernels.cos(q[0]), kernels.cos(q[0] + q[1])))

    def terms(self, q, qd):
        """D, C qd, G, F with one sin/cos reduction per angle (q2, q1, q1 + q2)."""
        s2, c2 = kernels.sincos(q[1])
        _, c1 = kernels.sincos(q[0])
        _, c12 = kernels.sincos(q[0] + q[1])
        h = self._coriolis_factor(s2)
        coriolis = kernels.vector([-h * qd[1] * (2 * qd[0] + qd[1]), h * qd[0] ** 2])
        return (kernels.entries(self._mass_rows(c2)), coriolis,
                kernels.vector(self._gravity_entries(c1, c12)), self.friction(qd))

    def potential_energy(self, q):
        m1, m2, L1, L2, g = self.m1, self.m2, self.L1, self.L2, self.g
        s1, s12 = kernels.sin(q[0]), kernels.sin(q[0] + q[1])
        return g * (0.5 * m1 * L1 * s1 + m2 * (L1 * s1 + 0.5 * L2 * s12))
