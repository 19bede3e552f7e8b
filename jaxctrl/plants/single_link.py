"""The two-mass single-link robot of §1.3 and §2.3 (Spong & Vidyasagar 2008).

Parameters (§2.3): Jm = 9e-4 kg m^2 (motor), Ja = 10.9 kg m^2 (arm), fm = 6.3e-2 (motor viscous
friction), ka = 1.5e5 (spring), da = 70 (damping), r = 1/118 (gear ratio).

The controlled and measured coordinate is the motor angle phi_m (the output of Eq. 1.15 is the
motor velocity), so both models have one joint, q = phi_m.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from .._validation import check_nonnegative, check_positive
from ..fast_paths import kernels
from ..friction import Friction
from ._base import AbstractManipulator, AbstractPlant


class SingleLinkRigid(AbstractManipulator):
    """Rigid two-mass single-link robot, Eq. (1.10): (Jm + r^2 Ja) phi_m'' + fm phi_m' = tau.

    Example:
        >>> plant = SingleLinkRigid()
        >>> plant.mass_matrix(jnp.zeros(1))  # doctest: +SKIP
        Array([[0.00168284]], dtype=float64)
    """

    n_dof: ClassVar[int] = 1
    parameter_names: ClassVar[tuple[str, ...]] = ("Jm", "Ja")

    Jm: Array
    Ja: Array
    r: Array
    joint_friction: Friction
    name: str = eqx.field(static=True)

    def __init__(self, Jm=9e-4, Ja=10.9, fm=6.3e-2, r=1.0 / 118.0, name="single_link_rigid"):
        self.name = name
        self.Jm, self.Ja, self.r = jnp.asarray(Jm), jnp.asarray(Ja), jnp.asarray(r)
        self.joint_friction = Friction(viscous=jnp.reshape(fm, (1,)), coulomb=jnp.zeros(1))

    def __check_init__(self):
        for name in ("Jm", "Ja", "r"):
            check_positive("single_link_rigid", name, getattr(self, name))

    @property
    def fm(self):
        """Motor viscous friction coefficient."""
        return self.joint_friction.viscous[0]

    def mass_matrix(self, q):
        return jnp.reshape(self.Jm + self.r**2 * self.Ja, (1, 1))

    def coriolis(self, q, qd):
        return jnp.zeros((1, 1), dtype=qd.dtype)

    def gravity(self, q):
        return jnp.zeros_like(q)

    def potential_energy(self, q):
        # The arm moves in a horizontal plane (§1.3.1): V = 0 (Eq. 1.4).
        return jnp.zeros((), dtype=q.dtype)


class SingleLinkFlexible(AbstractPlant):
    """Flexible two-mass single-link robot, Eqs. (1.11)-(1.17).

    State: [phi_m, r phi_m - phi_a, phi_m', phi_a'], i.e. the state of Eq. (1.13) with the motor
    angle prepended so that position can be tracked:

        d/dt phi_m = phi_m'
        d/dt x     = A x + B u                              (1.14), (1.16), (1.17)

    Model-based controllers use the rigid model (1.10) as the nominal model (the limit
    ka -> infinity), so the flexibility is an unmodelled dynamic for them.
    """

    n_dof: ClassVar[int] = 1
    parameter_names: ClassVar[tuple[str, ...]] = ("Jm", "Ja", "fm", "ka", "da")

    Jm: Array = eqx.field(converter=jnp.asarray, default=9e-4)
    Ja: Array = eqx.field(converter=jnp.asarray, default=10.9)
    fm: Array = eqx.field(converter=jnp.asarray, default=6.3e-2)
    ka: Array = eqx.field(converter=jnp.asarray, default=1.5e5)
    da: Array = eqx.field(converter=jnp.asarray, default=70.0)
    r: Array = eqx.field(converter=jnp.asarray, default=1.0 / 118.0)
    name: str = eqx.field(static=True, default="single_link_flexible")

    def __check_init__(self):
        for name in ("Jm", "Ja", "ka", "r"):
            check_positive("single_link_flexible", name, getattr(self, name))
        for name in ("fm", "da"):
            check_nonnegative("single_link_flexible", name, getattr(self, name))

    def state_space(self):
        """(A, B, C) of Eqs. (1.16)-(1.17) on the state of Eq. (1.13)."""
        Jm, Ja, fm, ka, da, r = self.Jm, self.Ja, self.fm, self.ka, self.da, self.r
        zero, one = jnp.zeros_like(Jm), jnp.ones_like(Jm)
        A = kernels.matrix([
            [zero, r, -one],
            [-r * ka / Jm, -(fm + r**2 * da) / Jm, r * da / Jm],
            [ka / Ja, r * da / Ja, -da / Ja],
        ])
        B = kernels.vector([zero, one / Jm, zero])
        C = kernels.vector([zero, one, zero])
        return A, B, C

    def initial_state(self, q0, qd0):
        # Start undeflected: phi_a = r phi_m and phi_a' = r phi_m'.
        q0, qd0 = jnp.asarray(q0), jnp.asarray(qd0)
        return jnp.concatenate([q0, jnp.zeros_like(q0), qd0, self.r * qd0])

    def dynamics(self, t, state, tau):
        A, B, _ = self.state_space()
        x = state[1:]
        x_dot = kernels.matvec(A, x) + B * tau[0]
        return kernels.vector([state[2], x_dot[0], x_dot[1], x_dot[2]])

    def measure(self, state):
        return state[0:1], state[2:3]

    @property
    def nominal_model(self) -> SingleLinkRigid:
        return SingleLinkRigid(Jm=self.Jm, Ja=self.Ja, fm=self.fm, r=self.r)
