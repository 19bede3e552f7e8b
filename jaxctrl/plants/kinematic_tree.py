"""A fixed-base kinematic tree of rigid bodies: any arm, by the recursive algorithms.

Body i (i = 0 .. n-1, parents before children) hangs from body `parents[i]` (-1: the fixed base)
through one actuated joint: revolute about, or prismatic along, the unit `axes[i]` of its joint
frame. `tree_rotations[i]` and `tree_translations[i]` place the joint frame in the parent body's
frame (E and r of `spatial.plucker`); the body's frame is the joint frame moved by q_i.

    inverse dynamics   tau = RNEA(q, qd, qdd)       (recursive Newton-Euler, Featherstone 5.3)
    mass matrix        D(q) = CRBA(q)               (composite rigid bodies, Featherstone 6.2)
    gravity            G(q) = RNEA(q, 0, 0)
    Coriolis torque    C(q, qd) qd = RNEA(q, qd, 0) without gravity
    Coriolis matrix    C_ij = sum_k (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qd_k / 2
                       (Christoffel symbols of D by forward-mode autodiff: D_dot - 2C is
                       skew-symmetric by construction)
    forward dynamics   qdd = D^-1 (tau - C qd - G - F) by a Cholesky factorisation

Mass, centre of mass and rotational inertia (about the centre of mass, body axes, as
(ixx, iyy, izz, ixy, ixz, iyz)) of every body are array leaves named in `parameter_names`, so
`disturbances.perturb_parameters` perturbs any arm. `jaxctrl.plants.from_urdf` builds one.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Array
from ..friction import Friction
from . import spatial
from ._base import AbstractManipulator

REVOLUTE, PRISMATIC = "revolute", "prismatic"


class KinematicTree(AbstractManipulator):
    """A fixed-base tree of rigid bodies with one revolute or prismatic joint each (module
    docstring). `joint_names` are the names of the joints in the order of q; the limits are
    per joint, NaN where the description gives none."""

    parameter_names: ClassVar[tuple[str, ...]] = ("masses", "coms", "inertias")

    masses: Array  # (n,)
    coms: Array  # (n, 3), body frame
    inertias: Array  # (n, 6): ixx, iyy, izz, ixy, ixz, iyz about the centre of mass
    tree_rotations: Array  # (n, 3, 3)
    tree_translations: Array  # (n, 3)
    axes: Array  # (n, 3), unit
    gravity_vector: Array  # (3,), in the base frame
    position_limits: Array  # (n, 2)
    velocity_limits: Array  # (n,)
    effort_limits: Array  # (n,)
    joint_friction: Friction
    parents: tuple = eqx.field(static=True)
    joint_types: tuple = eqx.field(static=True)
    joint_names: tuple = eqx.field(static=True)
    n_dof: int = eqx.field(static=True)
    name: str = eqx.field(static=True, default="kinematic_tree")

    def __check_init__(self):
        n = self.n_dof
        for i, p in enumerate(self.parents):
            if not -1 <= p < i:
                raise ValueError(f"KinematicTree: parameter 'parents' must list each body's parent "
                                 f"before it (-1 for the base), got parents[{i}] = {p}")
        bad = [t for t in self.joint_types if t not in (REVOLUTE, PRISMATIC)]
        if bad:
            raise ValueError(f"KinematicTree: joint types must be 'revolute' or 'prismatic', got {bad}")
        shapes = {"masses": (n,), "coms": (n, 3), "inertias": (n, 6), "tree_rotations": (n, 3, 3),
                  "tree_translations": (n, 3), "axes": (n, 3)}
        for field, shape in shapes.items():
            got = jnp.shape(getattr(self, field))
            if got != shape:
                raise ValueError(f"KinematicTree: parameter '{field}' must have shape {shape}, got {got}")
        if not (len(self.parents) == len(self.joint_types) == len(self.joint_names) == n):
            raise ValueError("KinematicTree: 'parents', 'joint_types' and 'joint_names' must have "
                             f"n_dof = {n} entries")

    @property
    def nominal_model(self) -> "KinematicTree":
        return self

    # kinematics --------------------------------------------------------------------------

    def _joint_transforms(self, q):
        """X_i (parent body -> body i) for every body, as 6x6 motion transforms."""
        out = []
        for i, kind in enumerate(self.joint_types):
            E_tree, r_tree = self.tree_rotations[i], self.tree_translations[i]
            if kind == REVOLUTE:
                # the body is the joint frame rotated by q_i: coordinates map by R^T
                E = spatial.axis_rotation(self.axes[i], q[i]).T @ E_tree
                r = r_tree
            else:
                E = E_tree
                r = r_tree + E_tree.T @ (self.axes[i] * q[i])
            out.append(spatial.plucker(E, r))
        return out

    def _motion_subspaces(self):
        zero = jnp.zeros_like(self.axes[0])
        return [jnp.concatenate([a, zero]) if kind == REVOLUTE else jnp.concatenate([zero, a])
                for a, kind in zip(self.axes, self.joint_types)]

    def _body_inertias(self):
        return [spatial.spatial_inertia(self.masses[i], self.coms[i],
                                        spatial.inertia_tensor(self.inertias[i]))
                for i in range(self.n_dof)]

    # the recursive algorithms ----------------------------------------------------------------

    def _rnea(self, X, qd, qdd, gravity: bool):
        """Joint forces of the motion (qd, qdd) at the transforms X (Featherstone, Table 5.1);
        gravity as a fictitious upward acceleration of the base."""
        S, inertia = self._motion_subspaces(), self._body_inertias()
        base = jnp.zeros(6, dtype=X[0].dtype)
        if gravity:
            base = base.at[3:].set(-self.gravity_vector)
        v, a, f = [], [], []
        for i, p in enumerate(self.parents):
            v_parent = jnp.zeros_like(base) if p < 0 else v[p]
            a_parent = base if p < 0 else a[p]
            vj = S[i] * qd[i]
            v.append(X[i] @ v_parent + vj)
            a.append(X[i] @ a_parent + S[i] * qdd[i] + spatial.cross_motion(v[i]) @ vj)
            f.append(inertia[i] @ a[i] + spatial.cross_force(v[i]) @ (inertia[i] @ v[i]))
        tau = [None] * self.n_dof
        for i in reversed(range(self.n_dof)):
            tau[i] = S[i] @ f[i]
            if self.parents[i] >= 0:
                f[self.parents[i]] = f[self.parents[i]] + X[i].T @ f[i]
        return jnp.stack(tau)

    def _crba(self, X):
        """D(q) by composite rigid bodies (Featherstone, Table 6.2)."""
        S, composite = self._motion_subspaces(), self._body_inertias()
        for i in reversed(range(self.n_dof)):
            p = self.parents[i]
            if p >= 0:
                composite[p] = composite[p] + X[i].T @ composite[i] @ X[i]
        D = [[None] * self.n_dof for _ in range(self.n_dof)]
        for i in range(self.n_dof):
            F = composite[i] @ S[i]
            D[i][i] = S[i] @ F
            j = i
            while self.parents[j] >= 0:
                F = X[j].T @ F
                j = self.parents[j]
                D[i][j] = D[j][i] = S[j] @ F
        zero = jnp.zeros_like(D[0][0])
        return jnp.stack([jnp.stack([zero if e is None else e for e in row]) for row in D])

    # AbstractManipulator ---------------------------------------------------------------------

    def inverse_dynamics(self, q, qd, qdd):
        """tau = D(q) qdd + C(q, qd) qd + G(q) (friction excluded), by RNEA."""
        return self._rnea(self._joint_transforms(q), qd, qdd, gravity=True)

    def mass_matrix(self, q):
        return self._crba(self._joint_transforms(q))

    def gravity(self, q):
        zero = jnp.zeros_like(q)
        return self._rnea(self._joint_transforms(q), zero, zero, gravity=True)

    def coriolis_torque(self, q, qd):
        return self._rnea(self._joint_transforms(q), qd, jnp.zeros_like(qd), gravity=False)

    def coriolis(self, q, qd):
        dD = jax.jacfwd(self.mass_matrix)(q)  # dD[i, j, k] = dD_ij / dq_k
        christoffel = 0.5 * (dD + jnp.swapaxes(dD, 1, 2) - jnp.transpose(dD, (2, 0, 1)))
        return christoffel @ qd

    def potential_energy(self, q):
        """V(q) = -sum_i m_i g . p_i, p_i the centre of mass of body i in the base frame."""
        total = jnp.zeros((), dtype=self.masses.dtype)
        for i, p_world in enumerate(self._com_positions(q)):
            total = total - self.masses[i] * (self.gravity_vector @ p_world)
        return total

    def _com_positions(self, q):
        """Each body's centre of mass in the base frame."""
        X = self._joint_transforms(q)
        rotations, origins = [], []  # body -> base rotation and body origin in the base
        for i, p in enumerate(self.parents):
            E, r = X[i][:3, :3], _translation(X[i])
            R_parent = jnp.eye(3, dtype=E.dtype) if p < 0 else rotations[p]
            o_parent = jnp.zeros(3, dtype=E.dtype) if p < 0 else origins[p]
            rotations.append(R_parent @ E.T)
            origins.append(o_parent + R_parent @ r)
        return [o + R @ c for o, R, c in zip(origins, rotations, self.coms)]

    def terms(self, q, qd):
        X = self._joint_transforms(q)
        zero = jnp.zeros_like(qd)
        return (self._crba(X), self._rnea(X, qd, zero, gravity=False),
                self._rnea(X, zero, zero, gravity=True), self.friction(qd))

    def forward_dynamics(self, q, qd, tau):
        D, Cqd, G, F = self.terms(q, qd)
        factor = jax.scipy.linalg.cho_factor(D)
        return jax.scipy.linalg.cho_solve(factor, tau - Cqd - G - F)


def _translation(X):
    """r of a Plucker transform X(E, r): the lower-left block is -E [r]x."""
    rx = -X[:3, :3].T @ X[3:, :3]
    return jnp.stack([rx[2, 1], rx[0, 2], rx[1, 0]])

