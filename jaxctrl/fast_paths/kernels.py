"""The CPU fast paths as functions that plants and controllers call by name.

A manipulator's vector field is a few products of (n, n) matrices with vectors, one solve
D(q) qdd = rhs and a handful of sin/cos, evaluated at every stage of every step of every
particle. Written with `jnp.linalg.solve`, `@` and `jnp.sin`, XLA's CPU backend runs them
under `vmap` as small LAPACK calls, batched `dot`s and element-at-a-time float64 sin/cos, each
its own kernel outside the step's fused arithmetic. These functions compute the same values
in forms that XLA fuses and vectorises:

| function            | fast form                                                     | plain form          |
|---------------------|---------------------------------------------------------------|---------------------|
| `sincos(x)`         | `trig.sincos` (one argument reduction, polynomials), batched   | `jnp.sin`, `jnp.cos`|
|                     | rollouts only                                                 |                     |
| `solve(A, b)`       | n <= 3: the adjugate (Cramer's rule), entry by entry           | `jnp.linalg.solve`  |
| `matvec(A, x)`      | n <= 4 columns: multiply-adds of entries                      | `A @ x`             |
| `rmatvec(A, x)`     | `A^T x` as a multiply and a sum along A's own axis             | `A.T @ x`           |
| `vector(entries)`   | entries to a vector by selects against one-hot masks           | `jnp.stack`         |
| `entries(rows)`     | a small matrix kept as its entries (`Small`), which `solve`     | `jnp.stack`         |
|                     | and `matvec` read one by one                                  |                     |
| `matrix(rows)`      | rows of entries to a matrix, the same way                     | `jnp.stack`         |
| `joined(entries)`   | a vector field's last entries joined by one concatenate       | `jnp.stack`         |
| `computed_once(v,a)`| each value divided by a runtime one: one loop that its readers | the values          |
|                     | load, not a copy in each (a URDF arm's D, h, the substitutions)|                     |

Under `vmap`, `jnp.stack` of per-row scalars is a stack along a new major axis and a
transpose (the batch axis goes first): a concatenate along the minor axis and a copy, which
XLA's CPU backend runs as branching per-element loops that do not vectorise, and every later
read of an entry is a strided slice of them. A select of each entry against a constant one-hot
mask is plain elementwise arithmetic, which XLA fuses with whatever computes the entries and
whatever reads them.

Which form runs is decided when a rollout is traced, by the `FastPaths` that
`jaxctrl.simulate` makes active for it (`active(paths)`, a context manager around the trace);
outside a rollout (a user calling `plant.mass_matrix(q)`) the plain forms run. Every form
gives the plain one's values to rounding (tested), works under `jit`, `vmap`, `grad` and
`jvp`, and a plant written in plain `jnp` works the same, only without this speed.
"""

from __future__ import annotations

import contextlib
import contextvars
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import trig

# the largest system solved by the adjugate, the most columns multiplied entry by entry
SOLVE_MAX = 3
MATVEC_MAX = 4
ASSEMBLE_MAX = 16  # entries of a vector or matrix assembled by selects
CONCATENATE_MAX = 7  # pieces of a concatenate XLA's CPU backend still fuses (JAX 0.12; 0.10's: 8)
ENTRY_ARITHMETIC_MAX = 2  # joints of a closed loop computed entry by entry (`entry_wise`)

_ACTIVE: contextvars.ContextVar = contextvars.ContextVar("jaxctrl_fast_paths", default=None)


@contextlib.contextmanager
def active(paths):
    """Make `paths` (a `FastPaths`, or None for the plain forms) the ones these functions use
    while the block runs (`jaxctrl.simulate` wraps its trace in it)."""
    token = _ACTIVE.set(paths)
    try:
        yield
    finally:
        _ACTIVE.reset(token)


def current() -> Optional[object]:
    """The `FastPaths` active now (None: the plain forms)."""
    return _ACTIVE.get()


def _on(name: str) -> bool:
    paths = _ACTIVE.get()
    return paths is not None and bool(getattr(paths, name))


def sincos(x):
    """(sin x, cos x); in a batched rollout with the "trig" path, one shared reduction."""
    if _on("trig"):
        return trig.sincos(x)
    return jnp.sin(x), jnp.cos(x)


def sin(x):
    """sin x (see `sincos`)."""
    return sincos(x)[0] if _on("trig") else jnp.sin(x)


def cos(x):
    """cos x (see `sincos`)."""
    return sincos(x)[1] if _on("trig") else jnp.cos(x)


def entry_wise(n: int) -> bool:
    """Whether a closed loop of n joints computes its torque and qdd joint by joint: the
    "entry_arithmetic" path with the adjugate solve, up to two joints.

    Under `vmap` a controller's (n,)-vectors are (N, n) arrays; XLA reads each of their
    columns in every entry of the torque and of qdd and, rather than recompute them, gives
    each its own loop. Written as lists of per-joint (N,) arrays, the whole vector field
    becomes one loop that ends in the `joined` qdd; in a single rollout the lists are scalars,
    with no small-vector loops at all. With three joints each joint's arithmetic recomputes
    what the joints share, and it measured no faster batched and slower alone
    (benchmarks/README.md, Run 17)."""
    return _on("entry_arithmetic") and _on("small_linalg") and n <= ENTRY_ARITHMETIC_MAX


def scalar_tree() -> bool:
    """Whether a `KinematicTree` runs its recursive algorithms on scalars with the geometry
    folded (the "scalar_tree" path, batched rollouts) rather than on 6x6 arrays."""
    return _on("scalar_tree")


def computed_once(values, anchor):
    """`values` (arrays in nested lists or tuples) with the "computed_once" path (batched
    rollouts of a `KinematicTree`) each divided by a runtime one, `anchor * 0 + 1`; else as
    they are. x / 1 is x exactly (finite, infinite or NaN), and 0 * a + 1 is 1 for every
    finite a (XLA folds no float x * 0): the values do not change (a non-finite anchor, a
    state that has already diverged, makes them NaN).

    Why: XLA's CPU backend copies a cheap producer into every loop that reads it. A URDF
    arm's mass-matrix entries and joint forces are the ends of long shared recursions, read
    by the Cholesky factor, the controller's D v and every entry of the solve; copied, each
    reader recomputes the recursions, and readers that slice an assembled vector (the solve's
    right-hand side) recompute every entry of it. A division is not cheap, so XLA gives each
    quotient one loop of its own, vectorised over the batch, which the readers load
    (benchmarks/README.md run 30). Python floats (the folded geometry's constants) are left
    as they are."""
    if not _on("computed_once"):
        return values
    one, done = anchor * 0 + 1, {}  # done: one quotient per value (D[i][j] is D[j][i])

    def once(x):
        if isinstance(x, (list, tuple)):
            return type(x)(once(e) for e in x)
        if x is None or isinstance(x, (int, float)):
            return x
        if id(x) not in done:
            done[id(x)] = (x, x / one)  # x kept alive so that its id stays its own
        return done[id(x)][1]
    return once(values)


def _small(name: str, size: int, limit: int) -> bool:
    return _on(name) and size <= limit


def solve(A, b):
    """x with A x = b, A (n, n), b (n,); by the adjugate for n <= 3 with "small_linalg"."""
    if isinstance(A, Small) and A.shape[0] > SOLVE_MAX:
        if A.positive_definite:
            n = A.shape[0]
            return joined(cholesky_solve_entries([list(r) for r in A.entries],
                                                 [b[i] for i in range(n)]))
        A = A.array()
    if isinstance(A, Small):
        n = A.shape[0]
        return joined(solve_entries([list(r) for r in A.entries], [b[i] for i in range(n)]))
    n = b.shape[0] if b.ndim == 1 else -1
    if not (A.ndim == 2 and A.shape == (n, n) and _small("small_linalg", n, SOLVE_MAX)):
        return jnp.linalg.solve(A, b)
    a = [[A[i, j] for j in range(n)] for i in range(n)]
    return joined(solve_entries(a, [b[i] for i in range(n)]))


def solve_entries(a, b):
    """x with a x = b from entries (a[i][j], b[i] scalars, n <= 3); returns [x_i]."""
    n = len(b)
    if n == 1:
        return [b[0] / a[0][0]]
    if n == 2:
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        return [(a[1][1] * b[0] - a[0][1] * b[1]) / det,
                (a[0][0] * b[1] - a[1][0] * b[0]) / det]
    # cofactors c_ij; x = adj(a) b / det with adj(a)_ij = c_ji
    c = [[a[(i + 1) % 3][(j + 1) % 3] * a[(i + 2) % 3][(j + 2) % 3]
          - a[(i + 1) % 3][(j + 2) % 3] * a[(i + 2) % 3][(j + 1) % 3] for j in range(3)]
         for i in range(3)]
    det = a[0][0] * c[0][0] + a[0][1] * c[0][1] + a[0][2] * c[0][2]
    return [(c[0][i] * b[0] + c[1][i] * b[1] + c[2][i] * b[2]) / det for i in range(3)]


def cholesky_solve_entries(a, b):
    """x with a x = b for a symmetric positive definite (entries a[i][j], b[i]): a = L L^T
    by Cholesky, then two triangular solves, all entry by entry; returns [x_i]."""
    n = len(b)
    L = [[None] * n for _ in range(n)]
    inverse = [None] * n  # 1 / L_jj
    for j in range(n):
        pivot = a[j][j]
        for k in range(j):
            pivot = pivot - L[j][k] * L[j][k]
        L[j][j] = jnp.sqrt(pivot)
        inverse[j] = 1.0 / L[j][j]
        for i in range(j + 1, n):
            e = a[i][j]
            for k in range(j):
                e = e - L[i][k] * L[j][k]
            L[i][j] = e * inverse[j]
    # "computed_once": each substitution's entry a quotient, its own loop (`computed_once`)
    divide = _on("computed_once")

    def pivot_step(e, i):
        return e / L[i][i] if divide else e * inverse[i]
    y = []
    for i in range(n):
        e = b[i]
        for k in range(i):
            e = e - L[i][k] * y[k]
        y.append(pivot_step(e, i))
    x = [None] * n
    for i in reversed(range(n)):
        e = y[i]
        for k in range(i + 1, n):
            e = e - L[k][i] * x[k]
        x[i] = pivot_step(e, i)
    return x


def matvec(A, x):
    """A @ x for A (m, n), x (n,); multiply-adds of entries for n <= 4 with "small_linalg"."""
    if isinstance(A, Small):
        return vector(_rows_times(A.entries, x))
    if not (A.ndim == 2 and x.ndim == 1 and _small("small_linalg", A.shape[1], MATVEC_MAX)
            and A.shape[0] <= MATVEC_MAX):
        return A @ x
    m, n = A.shape
    return vector(_rows_times([[A[i, j] for j in range(n)] for i in range(m)], x))


def matvec_entries(A: "Small", x) -> list:
    """A @ x as a list of entries, for A's entries (`Small`) and x a list (or vector)."""
    return _rows_times(A.entries, x)


def _rows_times(rows, x):
    out = []
    for row in rows:
        acc = row[0] * x[0]
        for j in range(1, len(row)):
            acc = acc + row[j] * x[j]
        out.append(acc)
    return out


def rmatvec(A, x):
    """A^T @ x for A (k, n), x (k,); with "small_linalg" a multiply and a sum over A's first
    axis (no transpose of A, no batched dot)."""
    if not (A.ndim == 2 and x.ndim == 1 and _on("small_linalg")):
        return A.T @ x
    return jnp.sum(A * x[:, None], axis=0)


@jax.tree_util.register_pytree_node_class
class Small:
    """A small matrix kept as its entries (rows of same-shaped arrays), for the kernels:
    `solve` and `matvec` read the entries themselves, so under `vmap` each is one contiguous
    array and nothing assembles the matrix. `array()` is the matrix; `entries(rows)` makes one
    (with "small_linalg"; otherwise it returns the array)."""

    def __init__(self, entries, positive_definite: bool = False):
        self.entries = tuple(tuple(row) for row in entries)
        self.positive_definite = positive_definite  # `solve` may factorise it by Cholesky

    @property
    def shape(self):
        return (len(self.entries), len(self.entries[0])) + tuple(jnp.shape(self.entries[0][0]))

    def __getitem__(self, index):
        i, j = index
        return self.entries[i][j]

    def array(self):
        return jnp.stack([jnp.stack(row) for row in self.entries])

    def tree_flatten(self):
        n = len(self.entries[0])
        return [e for row in self.entries for e in row], (n, self.positive_definite)

    @classmethod
    def tree_unflatten(cls, aux, leaves):
        n, positive_definite = aux
        return cls([leaves[i:i + n] for i in range(0, len(leaves), n)], positive_definite)


def entries(rows):
    """A small matrix from rows of entries: a `Small` with "small_linalg" (read entry by
    entry by `solve` and `matvec`), else the array."""
    rows = [list(row) for row in rows]
    if not _on("small_linalg") or len(rows) * len(rows[0]) > ASSEMBLE_MAX:
        return jnp.stack([jnp.stack(row) for row in rows])
    # no optimization_barrier: XLA's CPU pipeline removes it before fusion (the compiled
    # rollouts were identical with and without it, benchmarks/README.md run 18)
    flat = jnp.broadcast_arrays(*[e for row in rows for e in row])
    n = len(rows[0])
    return Small([flat[i:i + n] for i in range(0, len(flat), n)])


def spd_entries(rows):
    """A symmetric positive definite matrix (a mass matrix) from rows of entries, of any size:
    a `Small` that `solve` factorises by Cholesky entry by entry, with "small_linalg"; else the
    array."""
    rows = [list(row) for row in rows]
    if not _on("small_linalg"):
        return jnp.stack([jnp.stack(jnp.broadcast_arrays(*row)) for row in rows])
    flat = jnp.broadcast_arrays(*[e for row in rows for e in row])
    n = len(rows[0])
    return Small([flat[i:i + n] for i in range(0, len(flat), n)], positive_definite=True)


def as_array(A):
    """A `Small`'s matrix, or `A` itself."""
    return A.array() if isinstance(A, Small) else A


def _assemble(entries, shape):
    """Same-shaped entries (row-major, `shape` of them) as one array of shape `shape`
    followed by the entries' shape, by selects against one-hot masks."""
    entries = jnp.broadcast_arrays(*entries)
    extra = entries[0].ndim
    index = np.arange(len(entries)).reshape(shape).reshape(shape + (1,) * extra)
    out = jnp.broadcast_to(jnp.expand_dims(entries[0], tuple(range(len(shape)))),
                           shape + entries[0].shape)
    for k in range(1, len(entries)):
        out = jnp.where(index == k, jnp.expand_dims(entries[k], tuple(range(len(shape)))), out)
    return out


def vector(entries):
    """`jnp.stack(entries)`; with "select_assembly" (batched rollouts) assembled by selects
    (module docstring)."""
    entries = list(entries)
    if not _on("select_assembly") or len(entries) > ASSEMBLE_MAX:
        return jnp.stack(jnp.broadcast_arrays(*entries))
    return _assemble(entries, (len(entries),))


def joined(entries):
    """`jnp.stack(entries)`; with "select_assembly" (batched rollouts) as a concatenate of
    one-entry pieces, which under `vmap` joins the per-entry arrays along the minor axis.

    For the last values of a vector field (the solve's qdd): XLA fuses the arithmetic of
    every entry into that one concatenate, where the selects of `vector` keep each entry in
    a loop of its own that recomputes what the entries share (the sin/cos, D(q), the torque).
    XLA's CPU backend fuses no concatenate of more than `CONCATENATE_MAX` pieces; each piece
    then becomes a loop of its own, which again recomputes all they share (3.3x slower on the
    9-joint Panda, benchmarks/README.md run 24). More entries are joined as rows of at most
    that many, concatenated along a second axis and flattened.
    """
    entries = jnp.broadcast_arrays(*entries)
    n = len(entries)
    if not _on("select_assembly") or n > ASSEMBLE_MAX:
        return jnp.stack(entries)
    if n <= CONCATENATE_MAX:
        # reshape, not expand_dims: under vmap it keeps the batch axis first, so the pieces
        # are (N, 1) and the concatenate runs along the minor axis with no transpose after it
        return lax.concatenate([lax.reshape(x, (1,) + x.shape) for x in entries], 0)
    n_rows = -(-n // CONCATENATE_MAX)
    width = -(-n // n_rows)
    shape = entries[0].shape
    pieces = list(entries) + [jnp.zeros_like(entries[0])] * (n_rows * width - n)
    rows = [lax.concatenate([lax.reshape(x, (1, 1) + shape)
                             for x in pieces[r * width:(r + 1) * width]], 1)
            for r in range(n_rows)]
    return lax.reshape(lax.concatenate(rows, 0), (n_rows * width,) + shape)[:n]


def matrix(rows):
    """`jnp.stack([jnp.stack(row) for row in rows])`; with "select_assembly" assembled by
    selects (module docstring)."""
    rows = [list(row) for row in rows]
    m, n = len(rows), len(rows[0])
    if not _on("select_assembly") or m * n > ASSEMBLE_MAX:
        return jnp.stack([jnp.stack(jnp.broadcast_arrays(*row)) for row in rows])
    return _assemble([e for row in rows for e in row], (m, n))
