"""Planar serial chains of uniform rods, built with the autodiff Lagrangian builder.

`three_link_planar` is the 3-DOF planar articulated arm of §3.5 (after Lai et al. 2015):
m = 5.4, 29.5, 18.5 kg, L = 0.58, 0.5, 0.79 m, g = 9.8, friction F_i = c_i qd_i + c_i sign(qd_i)
with c = 5, 10, 15. The thesis prints no D, C, G for it; they follow from the conventions under
which (3.24) holds: uniform rods (centre of mass mid-link, inertia m L^2 / 12), relative joint
angles from the horizontal, gravity in the plane of motion. A two-link `PlanarChain` with the
§3.4 values reproduces the hand-written (3.24) exactly (tested).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from .._custom_types import Array
from .._validation import check_positive
from ..friction import Friction
from ._lagrangian import AbstractLagrangianManipulator, planar_chain_energies


class PlanarChain(AbstractLagrangianManipulator):
    """An n-link planar arm of uniform rods; D, C, G by autodiff of its energies."""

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
