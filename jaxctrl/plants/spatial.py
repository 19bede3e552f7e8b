"""3-vector algebra for rigid-body trees, with the tree's constant geometry folded in.

The recursive algorithms of `kinematic_tree` are written on 3-vectors and 3x3 matrices held as
tuples of scalars: Python floats for what the URDF fixes (joint axes, joint placements), JAX
arrays for what depends on q, qd or the inertial parameters. Every operation here folds an exact
0 or +-1 constant at trace time, so a joint about z or a placement rotated by a right angle costs
only the arithmetic it needs, and under `vmap` every remaining operation is elementwise on the
batch: XLA fuses a whole vector field into loops over the particles, with no small matrix
products, stacks or transposes. (Featherstone's 6D quantities in these pieces: a spatial motion
is (omega, v) and a spatial force (n, f), both at a body's origin in its axes.)
"""

from __future__ import annotations

from functools import reduce

import numpy as np

ZERO = 0.0
_SNAP = 1e-14  # geometry within this of 0 or +-1 is exactly that (cos(pi/2) = 6e-17 in rpy)


def constant(x) -> bool:
    return isinstance(x, (int, float))


def snap(value: float) -> float:
    """A geometric constant with rounding noise at 0 and +-1 removed."""
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) < _SNAP:
            return exact
    return float(value)


def mul(a, b):
    if constant(a):
        if a == 0:
            return ZERO
        if a == 1:
            return b
        if a == -1:
            return neg(b)
    if constant(b):
        if b == 0:
            return ZERO
        if b == 1:
            return a
        if b == -1:
            return neg(a)
    return a * b


def neg(a):
    return -a if not (constant(a) and a == 0) else ZERO


def add(a, b):
    if constant(a) and a == 0:
        return b
    if constant(b) and b == 0:
        return a
    return a + b


def sub(a, b):
    if constant(b) and b == 0:
        return a
    if constant(a) and a == 0:
        return neg(b)
    return a - b


def total(terms):
    return reduce(add, terms, ZERO)


def dot(a, b):
    return total(mul(x, y) for x, y in zip(a, b))


def cross(a, b):
    return (sub(mul(a[1], b[2]), mul(a[2], b[1])),
            sub(mul(a[2], b[0]), mul(a[0], b[2])),
            sub(mul(a[0], b[1]), mul(a[1], b[0])))


def vadd(a, b):
    return tuple(add(x, y) for x, y in zip(a, b))


def vsub(a, b):
    return tuple(sub(x, y) for x, y in zip(a, b))


def scale(s, v):
    return tuple(mul(s, x) for x in v)


def matvec(M, x):
    """M x, M as rows."""
    return tuple(dot(row, x) for row in M)


def rmatvec(M, x):
    """M^T x."""
    return tuple(total(mul(M[k][i], x[k]) for k in range(3)) for i in range(3))


def transpose(M):
    return tuple(tuple(M[k][i] for k in range(3)) for i in range(3))


def axis_rotation(axis, s, c):
    """Rodrigues, R = c 1 + s [a]x + (1 - c) a a^T, from (sin, cos) of the angle about the
    unit `axis` (constant entries that are 0 fold away)."""
    one_minus_c = sub(1.0, c)
    skew = ((ZERO, neg(axis[2]), axis[1]), (axis[2], ZERO, neg(axis[0])),
            (neg(axis[1]), axis[0], ZERO))
    return tuple(tuple(add(add(c if i == j else ZERO, mul(skew[i][j], s)),
                           mul(mul(axis[i], axis[j]), one_minus_c)) for j in range(3))
                 for i in range(3))


# symmetric 3x3 matrices as (xx, yy, zz, xy, xz, yz) -------------------------------------------
_SYM = ((0, 3, 4), (3, 1, 5), (4, 5, 2))


def sym_matvec(J, x):
    return tuple(dot([J[k] for k in _SYM[i]], x) for i in range(3))


def sym_rotate(R, J):
    """R J R^T for R as rows, J symmetric (six entries)."""
    RJ = [sym_matvec(J, R[i]) for i in range(3)]  # row i of R J = (J R_i^T)^T, J symmetric
    def entry(i, j):
        return dot(RJ[i], R[j])
    return (entry(0, 0), entry(1, 1), entry(2, 2), entry(0, 1), entry(0, 2), entry(1, 2))


def sym_shift(J, mass, h, r):
    """The rotational inertia about a point r behind the origin (parallel axes without the
    centre of mass): J - (r h^T + h r^T) + 2 (h . r) 1 - m (r r^T - |r|^2 1), for J about the
    origin and h = m c its first moment, all in one frame. Exact for composites (no division
    by m)."""
    hr2 = mul(2.0, dot(h, r))
    rr = dot(r, r)
    out = []
    for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
        e = sub(J[_SYM[i][j]], add(mul(r[i], h[j]), mul(h[i], r[j])))
        e = sub(e, mul(mass, mul(r[i], r[j])))
        if i == j:
            e = add(e, add(hr2, mul(mass, rr)))
        out.append(e)
    return tuple(out)


def constant_matrix(M) -> tuple:
    """A constant 3x3 matrix as snapped float rows."""
    return tuple(tuple(snap(float(x)) for x in row) for row in np.asarray(M, dtype=float))


def constant_vector(v) -> tuple:
    return tuple(snap(float(x)) for x in np.asarray(v, dtype=float))


def matmul(A, B):
    """A B, both as rows."""
    return tuple(tuple(total(mul(A[i][k], B[k][j]) for k in range(3)) for j in range(3))
                 for i in range(3))
