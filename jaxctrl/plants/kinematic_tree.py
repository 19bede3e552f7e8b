"""A fixed-base kinematic tree of rigid bodies: any arm, by the recursive algorithms.

Body i (i = 0 .. n-1, parents before children) hangs from body `parents[i]` (-1: the fixed base)
through one actuated joint: revolute about, or prismatic along, the unit `axes[i]` of its joint
frame. The joint frame sits at `tree_translations[i]` in the parent body's frame, whose
coordinates it maps to its own by `tree_rotations[i]`; the body's frame is the joint frame moved
by q_i.

    inverse dynamics   tau = RNEA(q, qd, qdd)       (recursive Newton-Euler, Featherstone 5.3)
    mass matrix        D(q) = CRBA(q)               (composite rigid bodies, Featherstone 6.2)
    gravity            G(q) = RNEA(q, 0, 0)
    Coriolis torque    C(q, qd) qd = RNEA(q, qd, 0) without gravity
    Coriolis matrix    C_ij = sum_k (dD_ij/dq_k + dD_ik/dq_j - dD_jk/dq_i) qd_k / 2
                       (Christoffel symbols of D by forward-mode autodiff: D_dot - 2C is
                       skew-symmetric by construction)
    forward dynamics   qdd = D^-1 (tau - C qd - G - F) by a Cholesky factorisation

In a batched rollout (the "scalar_tree" fast path) the algorithms run on 3-vectors (`spatial`)
with the geometry (axes, joint placements, gravity) as constants of the trace, folded where they
are 0 or +-1: no per-arm derivation, and under `vmap` a vector field of elementwise arithmetic
only. Elsewhere they run on 6-vectors and 6x6 arrays (`tree_arrays`): a tenth of the
operations to trace, linearise and compile. Mass, centre of mass and rotational inertia
(about the centre of mass, body axes, as (ixx, iyy, izz, ixy, ixz, iyz)) of every body are array
leaves named in `parameter_names`, so `disturbances.perturb_parameters` perturbs any arm.
`jaxctrl.plants.from_urdf` builds one.
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array
from ..fast_paths import kernels
from ..friction import Friction
from . import spatial as sp
from . import tree_arrays
from ._base import AbstractManipulator

REVOLUTE, PRISMATIC = "revolute", "prismatic"
_ZEROS = (sp.ZERO,) * 3


class KinematicTree(AbstractManipulator):
    """A fixed-base tree of rigid bodies with one revolute or prismatic joint each (module
    docstring). `joint_names` are the names of the joints in the order of q; the limits are
    per joint, NaN where the description gives none. The geometry fields are static (nested
    tuples of floats); the inertial ones are arrays."""

    parameter_names: ClassVar[tuple[str, ...]] = ("masses", "coms", "inertias")

    masses: Array  # (n,)
    coms: Array  # (n, 3), body frame
    inertias: Array  # (n, 6): ixx, iyy, izz, ixy, ixz, iyz about the centre of mass
    position_limits: Array  # (n, 2)
    velocity_limits: Array  # (n,)
    effort_limits: Array  # (n,)
    joint_friction: Friction
    tree_rotations: tuple = eqx.field(static=True)  # n rows-of-3x3
    tree_translations: tuple = eqx.field(static=True)  # n 3-vectors
    axes: tuple = eqx.field(static=True)  # n unit 3-vectors
    gravity_vector: tuple = eqx.field(static=True)  # in the base frame, m/s^2
    parents: tuple = eqx.field(static=True)
    joint_types: tuple = eqx.field(static=True)
    joint_names: tuple = eqx.field(static=True)
    n_dof: int = eqx.field(static=True)
    name: str = eqx.field(static=True, default="kinematic_tree")
    # |D(q_c)^-1 u| per joint, u the effort limits, q_c the middle of the position ranges: the
    # accelerations the limits give, which size the default corrective gains (controllers/_sized)
    effort_accelerations: tuple | None = eqx.field(static=True, default=None)
    # (fastest friction mode's rate 1/s, lambda_max(D(q_c)^-1)) of the arm as loaded: what
    # `step_size` falls back to where the parameters are traced (the step and the sizing then
    # stay those of the loaded arm)
    nominal_rates: tuple | None = eqx.field(static=True, default=None)

    def __init__(self, *, masses, coms, inertias, tree_rotations, tree_translations, axes,
                 parents, joint_types, joint_names, gravity_vector=(0.0, 0.0, -9.81),
                 position_limits=None, velocity_limits=None, effort_limits=None,
                 joint_friction=None, name="kinematic_tree", effort_accelerations=None,
                 nominal_rates=None):
        n = len(parents)
        self.n_dof, self.name = n, name
        self.parents, self.joint_types, self.joint_names = (tuple(parents), tuple(joint_types),
                                                            tuple(joint_names))
        self.masses, self.coms, self.inertias = (jnp.asarray(masses), jnp.asarray(coms),
                                                 jnp.asarray(inertias))
        shapes = {"tree_rotations": (n, 3, 3), "tree_translations": (n, 3), "axes": (n, 3),
                  "gravity_vector": (3,)}
        geometry = {}
        for field, shape in shapes.items():
            value = np.asarray(locals()[field], dtype=float)
            if value.shape != shape:
                raise ValueError(f"KinematicTree: parameter '{field}' must have shape {shape}, "
                                 f"got {value.shape}")
            geometry[field] = value
        axes = geometry["axes"] / np.linalg.norm(geometry["axes"], axis=1, keepdims=True)
        self.tree_rotations = tuple(sp.constant_matrix(E) for E in geometry["tree_rotations"])
        self.tree_translations = tuple(sp.constant_vector(r) for r in geometry["tree_translations"])
        self.axes = tuple(sp.constant_vector(a) for a in axes)
        self.gravity_vector = sp.constant_vector(geometry["gravity_vector"])
        nan = np.full(n, np.nan)
        self.position_limits = jnp.asarray(np.stack([nan, nan], 1) if position_limits is None
                                           else position_limits, dtype=float)
        self.velocity_limits = jnp.asarray(nan if velocity_limits is None else velocity_limits,
                                           dtype=float)
        self.effort_limits = jnp.asarray(nan if effort_limits is None else effort_limits,
                                         dtype=float)
        self.joint_friction = Friction.none(n) if joint_friction is None else joint_friction
        self.effort_accelerations = (None if effort_accelerations is None
                                     else tuple(float(a) for a in effort_accelerations))
        self.nominal_rates = (None if nominal_rates is None
                              else tuple(float(r) for r in nominal_rates))

    def __check_init__(self):
        n = self.n_dof
        for i, p in enumerate(self.parents):
            if not -1 <= p < i:
                raise ValueError(f"KinematicTree: parameter 'parents' must list each body's parent "
                                 f"before it (-1 for the base), got parents[{i}] = {p}")
        bad = [t for t in self.joint_types if t not in (REVOLUTE, PRISMATIC)]
        if bad:
            raise ValueError(f"KinematicTree: joint types must be 'revolute' or 'prismatic', got {bad}")
        shapes = {"masses": (n,), "coms": (n, 3), "inertias": (n, 6), "position_limits": (n, 2),
                  "velocity_limits": (n,), "effort_limits": (n,)}
        for field, shape in shapes.items():
            got = jnp.shape(getattr(self, field))
            if got != shape:
                raise ValueError(f"KinematicTree: parameter '{field}' must have shape {shape}, got {got}")
        if not (len(self.joint_types) == len(self.joint_names) == n):
            raise ValueError("KinematicTree: 'parents', 'joint_types' and 'joint_names' must have "
                             f"n_dof = {n} entries")

    @property
    def nominal_model(self) -> "KinematicTree":
        return self

    # the joints and bodies as 3-vector pieces ----------------------------------------------

    def _joints(self, q):
        """Per joint: the rotation taking body coordinates to joint coordinates (revolute) or
        the body origin's offset in the joint frame (prismatic); the other is None."""
        out = []
        for i, kind in enumerate(self.joint_types):
            if kind == REVOLUTE:
                s, c = kernels.sincos(q[i])
                out.append((sp.axis_rotation(self.axes[i], s, c), None))
            else:
                out.append((None, sp.scale(q[i], self.axes[i])))
        return out

    def _to_body(self, i, joint, w, v):
        """A spatial motion (w, v) of the parent body's frame in body i's."""
        E, r = self.tree_rotations[i], self.tree_translations[i]
        w_j, v_j = sp.matvec(E, w), sp.matvec(E, sp.vsub(v, sp.cross(r, w)))
        R, p = joint
        if R is not None:
            return sp.rmatvec(R, w_j), sp.rmatvec(R, v_j)
        return w_j, sp.vsub(v_j, sp.cross(p, w_j))

    def _to_parent(self, i, joint, n, f):
        """A spatial force (n, f) of body i's frame in its parent's (X^T f)."""
        R, p = joint
        if R is not None:
            n_j, f_j = sp.matvec(R, n), sp.matvec(R, f)
        else:
            n_j, f_j = sp.vadd(n, sp.cross(p, f)), f
        E, r = self.tree_rotations[i], self.tree_translations[i]
        f_p = sp.rmatvec(E, f_j)
        return sp.vadd(sp.rmatvec(E, n_j), sp.cross(r, f_p)), f_p

    def _inertia_to_parent(self, i, joint, m, h, J):
        """A (composite) inertia (mass, first moment, rotational inertia about the origin) of
        body i's frame in its parent's."""
        R, p = joint
        if R is not None:
            h, J = sp.matvec(R, h), sp.sym_rotate(R, J)
        else:
            h, J = sp.vadd(h, sp.scale(m, p)), sp.sym_shift(J, m, h, p)
        E, r = self.tree_rotations[i], self.tree_translations[i]
        Et = sp.transpose(E)
        h, J = sp.matvec(Et, h), sp.sym_rotate(Et, J)
        return m, sp.vadd(h, sp.scale(m, r)), sp.sym_shift(J, m, h, r)

    def _subspace(self, i):
        """S_i as (angular, linear) parts."""
        a = self.axes[i]
        return (a, _ZEROS) if self.joint_types[i] == REVOLUTE else (_ZEROS, a)

    def _body_inertias(self):
        """Per body (m, h = m c, J about the body origin) from the inertial leaves."""
        out = []
        for i in range(self.n_dof):
            m, c = self.masses[i], tuple(self.coms[i, k] for k in range(3))
            J = tuple(self.inertias[i, k] for k in range(6))
            out.append((m, sp.scale(m, c), sp.sym_shift(J, m, _ZEROS, c)))  # about the origin
        return out

    # the recursive algorithms, unrolled over the bodies ----------------------------------------

    def _rnea(self, joints, bodies, qd=None, qdd=None, gravity=True):
        """Joint forces of the motion (qd, qdd) (None: zero) as a list (Featherstone, Table
        5.1); gravity as a fictitious upward acceleration of the base. `bodies`: the
        `_body_inertias`, computed once for every pass at a state."""
        base = (_ZEROS, tuple(sp.neg(g) for g in self.gravity_vector) if gravity else _ZEROS)
        v, a, f = [], [], []
        for i, p in enumerate(self.parents):
            Sw, Sv = self._subspace(i)
            w, lin = self._to_body(i, joints[i], *((_ZEROS, _ZEROS) if p < 0 else v[p]))
            aw, al = self._to_body(i, joints[i], *(base if p < 0 else a[p]))
            if qd is not None:  # v_i = X v_p + S qd_i;  a_i += v_i x (S qd_i)
                jw, jv = sp.scale(qd[i], Sw), sp.scale(qd[i], Sv)
                aw = sp.vadd(aw, sp.cross(w, jw))
                al = sp.vadd(al, sp.vadd(sp.cross(lin, jw), sp.cross(w, jv)))
                w, lin = sp.vadd(w, jw), sp.vadd(lin, jv)
            if qdd is not None:
                aw, al = sp.vadd(aw, sp.scale(qdd[i], Sw)), sp.vadd(al, sp.scale(qdd[i], Sv))
            v.append((w, lin))
            a.append((aw, al))
            n_i, f_i = _inertia_times(bodies[i], aw, al)
            if qd is not None:  # + v x* (I v)
                In, If = _inertia_times(bodies[i], w, lin)
                n_i = sp.vadd(n_i, sp.vadd(sp.cross(w, In), sp.cross(lin, If)))
                f_i = sp.vadd(f_i, sp.cross(w, If))
            f.append((n_i, f_i))
        tau = [None] * self.n_dof
        for i in reversed(range(self.n_dof)):
            Sw, Sv = self._subspace(i)
            tau[i] = sp.add(sp.dot(Sw, f[i][0]), sp.dot(Sv, f[i][1]))
            p = self.parents[i]
            if p >= 0:
                n_p, f_p = self._to_parent(i, joints[i], *f[i])
                f[p] = (sp.vadd(f[p][0], n_p), sp.vadd(f[p][1], f_p))
        return tau

    def _crba(self, joints, bodies):
        """D(q) as rows of entries (Featherstone, Table 6.2)."""
        composite = list(bodies)
        for i in reversed(range(self.n_dof)):
            p = self.parents[i]
            if p >= 0:
                m, h, J = self._inertia_to_parent(i, joints[i], *composite[i])
                mp, hp, Jp = composite[p]
                composite[p] = (mp + m, sp.vadd(hp, h), tuple(map(sp.add, Jp, J)))
        n = self.n_dof
        D = [[sp.ZERO] * n for _ in range(n)]
        for i in range(n):
            Sw, Sv = self._subspace(i)
            m, h, J = composite[i]
            # F = I_c S_i: (J Sw + h x Sv, m Sv - h x Sw)
            F = (sp.vadd(sp.sym_matvec(J, Sw), sp.cross(h, Sv)),
                 sp.vsub(sp.scale(m, Sv), sp.cross(h, Sw)))
            D[i][i] = sp.add(sp.dot(Sw, F[0]), sp.dot(Sv, F[1]))
            j = i
            while self.parents[j] >= 0:
                F = self._to_parent(j, joints[j], *F)
                j = self.parents[j]
                Sw, Sv = self._subspace(j)
                D[i][j] = D[j][i] = sp.add(sp.dot(Sw, F[0]), sp.dot(Sv, F[1]))
        return D

    # AbstractManipulator ---------------------------------------------------------------------

    def _entries(self, x):
        return [x[i] for i in range(self.n_dof)]

    def _vector(self, entries, like):
        return kernels.vector(_lifted(entries, like))

    def _arrays(self, q):
        """The array form's geometry, transforms X_i(q) and spatial inertias."""
        geometry = tree_arrays.Geometry(self, jnp.result_type(q))
        return (geometry, tree_arrays.transforms(geometry, q),
                tree_arrays.spatial_inertias(self, geometry))

    def inverse_dynamics(self, q, qd, qdd):
        """tau = D(q) qdd + C(q, qd) qd + G(q) (friction excluded), by RNEA."""
        if not kernels.scalar_tree():
            return tree_arrays.rnea(*self._arrays(q), qd, qdd)
        tau = self._rnea(self._joints(q), self._body_inertias(), self._entries(qd),
                         self._entries(qdd))
        return self._vector(tau, q)

    def mass_matrix(self, q):
        if not kernels.scalar_tree():
            return tree_arrays.crba(*self._arrays(q))
        return kernels.as_array(_matrix(self._crba(self._joints(q), self._body_inertias()), q))

    def gravity(self, q):
        if not kernels.scalar_tree():
            return tree_arrays.rnea(*self._arrays(q))
        return self._vector(self._rnea(self._joints(q), self._body_inertias()), q)

    def coriolis_torque(self, q, qd):
        if not kernels.scalar_tree():
            return tree_arrays.rnea(*self._arrays(q), qd, gravity=False)
        return self._vector(self._rnea(self._joints(q), self._body_inertias(), self._entries(qd),
                                       gravity=False), q)

    def coriolis(self, q, qd):
        dD = jax.jacfwd(self.mass_matrix)(q)  # dD[i, j, k] = dD_ij / dq_k
        christoffel = 0.5 * (dD + jnp.swapaxes(dD, 1, 2) - jnp.transpose(dD, (2, 0, 1)))
        return christoffel @ qd

    def potential_energy(self, q):
        """V(q) = -sum_i m_i g . p_i, p_i the centre of mass of body i in the base frame."""
        total = jnp.zeros_like(q[0])
        for i, p_world in enumerate(self._com_positions(q)):
            total = total - self.masses[i] * sp.dot(self.gravity_vector, p_world)
        return total

    def _com_positions(self, q):
        """Each body's centre of mass in the base frame."""
        rotations, origins = [], []  # body -> base rotation and body origin in the base
        eye = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        for i, (p, (R, offset)) in enumerate(zip(self.parents, self._joints(q))):
            R_parent = eye if p < 0 else rotations[p]
            o_parent = _ZEROS if p < 0 else origins[p]
            to_joint = sp.matmul(R_parent, sp.transpose(self.tree_rotations[i]))
            o_joint = sp.vadd(o_parent, sp.matvec(R_parent, self.tree_translations[i]))
            if R is not None:
                rotations.append(sp.matmul(to_joint, R))
                origins.append(o_joint)
            else:
                rotations.append(to_joint)
                origins.append(sp.vadd(o_joint, sp.matvec(to_joint, offset)))
        return [sp.vadd(o, sp.matvec(R, tuple(self.coms[i, k] for k in range(3))))
                for i, (o, R) in enumerate(zip(origins, rotations))]

    def terms(self, q, qd):
        """(D, C qd, G, F) sharing the joint transforms; D as entries (`kernels.Small`, solved
        by Cholesky) in a rollout with the "small_linalg" path."""
        if not kernels.scalar_tree():
            geometry, X, I = self._arrays(q)
            return (tree_arrays.crba(geometry, X, I),
                    tree_arrays.rnea(geometry, X, I, qd, gravity=False),
                    tree_arrays.rnea(geometry, X, I), self.friction(qd))
        joints, bodies = self._joints(q), self._body_inertias()
        D = self._crba(joints, bodies)
        Cqd = self._rnea(joints, bodies, self._entries(qd), gravity=False)
        G = self._rnea(joints, bodies)
        return (_matrix(D, q), self._vector(Cqd, q), self._vector(G, q), self.friction(qd))

    def evaluated_terms(self, q, qd):
        """(D, (C qd + G,), F): the sum by one RNEA pass, with gravity, sharing the joint
        transforms and the body inertias with the CRBA (what the closed loop evaluates)."""
        if not kernels.scalar_tree():
            geometry, X, I = self._arrays(q)
            return (tree_arrays.crba(geometry, X, I), (tree_arrays.rnea(geometry, X, I, qd),),
                    self.friction(qd))
        D, h = self._mass_and_bias(q, qd)
        return _matrix(D, q), (self._vector(h, q),), self.friction(qd)

    def _mass_and_bias(self, q, qd):
        """D's rows and h = C qd + G as entries, by the CRBA and one RNEA pass sharing the
        joint transforms and body inertias; the transforms, D and h each computed once in a
        batched rollout (`kernels.computed_once`)."""
        joints = kernels.computed_once(self._joints(q), q[0])
        bodies = self._body_inertias()
        return kernels.computed_once((self._crba(joints, bodies),
                                      self._rnea(joints, bodies, self._entries(qd))), q[0])

    def solve_mass(self, D, rhs):
        """D^-1 rhs by a Cholesky factorisation (entry by entry in the scalar form; D is
        positive definite)."""
        if not kernels.scalar_tree():
            return tree_arrays.solve_mass(kernels.as_array(D), rhs)
        n = self.n_dof
        entries = D.entries if isinstance(D, kernels.Small) else [[D[i, j] for j in range(n)]
                                                                   for i in range(n)]
        return kernels.solve(kernels.Small(entries, positive_definite=True), rhs)

    def forward_dynamics(self, q, qd, tau):
        if not kernels.scalar_tree():
            D, (h,), F = self.evaluated_terms(q, qd)
            return tree_arrays.solve_mass(D, tau - h - F)
        D, h = self._mass_and_bias(q, qd)
        F = self.friction(qd)
        rhs = [tau[i] - h[i] - F[i] for i in range(self.n_dof)]
        D = [_lifted(row, q) for row in D]
        return kernels.joined(kernels.cholesky_solve_entries(D, rhs))


def _inertia_times(body, w, v):
    """I (w, v) for an inertia (m, h, J) at the origin: (J w + h x v, m v - h x w)."""
    m, h, J = body
    return (sp.vadd(sp.sym_matvec(J, w), sp.cross(h, v)), sp.vsub(sp.scale(m, v), sp.cross(h, w)))


def _matrix(rows, like):
    """D from its entries: a positive-definite `kernels.Small` with "small_linalg", else the
    array."""
    return kernels.spd_entries([_lifted(row, like) for row in rows])


def _lifted(entries, like):
    """The entries with trace-time constants (Python floats of the folded geometry) made arrays
    of `like`'s dtype and batch."""
    zero = jnp.zeros_like(like[0])
    return [e + zero if sp.constant(e) else e for e in entries]
