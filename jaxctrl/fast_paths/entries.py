"""The solver's state carried entry by entry (fast path "entry_state").

Under `vmap` the state of a swarm is a few (N, 3) arrays. Each stage of a Runge-Kutta step
rebuilds them from per-joint values, and XLA's CPU backend turns the rebuild into a
concatenate along the minor axis, whose fused loop branches per element and does not
vectorise; whatever computes the entries is fused into that loop and, for each output
column, evaluated again. Carried instead as one (N,) array per entry, the state never needs
a concatenate. Carried as entries, the step's arithmetic on the state runs over contiguous
rows, and the vector field sees vectors assembled by `kernels.vector` (selects, which XLA
folds away where an entry is read back). On by default in batched rollouts
(`FastPaths(entry_state=False)` turns it off): with the vector field's last entries joined by
one concatenate (`kernels.joined`) it gains most on the 3-DOF arms (benchmarks/README.md,
Run 17), at a longer compile where a controller's state has many small leaves.

`EntryLayout.of(tree)` describes a state pytree; `split` and `join` convert between it and its
entries (leaves with more than `max_entries` entries stay whole).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from . import kernels


class EntryLayout:
    """Which leaves of a state pytree are carried entry by entry, and their shapes."""

    def __init__(self, treedef, shapes, split_mask):
        self.treedef = treedef
        self.shapes = shapes
        self.split_mask = split_mask

    @classmethod
    def of(cls, tree, min_entries: int = 3, max_entries: int = 64) -> "EntryLayout":
        """Leaves of `min_entries` to `max_entries` entries are split. XLA's CPU backend
        emits a concatenate of two operands as a select, which vectorises; of three or more
        as a tree of branches, which does not: a 2-vector stays whole."""
        leaves, treedef = jax.tree_util.tree_flatten(tree)
        shapes = tuple(tuple(jnp.shape(x)) for x in leaves)
        mask = tuple(min_entries <= math.prod(s) <= max_entries and len(s) > 0 for s in shapes)
        return cls(treedef, shapes, mask)

    def split(self, tree):
        """The state as a tuple over leaves: a tuple of scalar entries, or the leaf itself."""
        leaves = self.treedef.flatten_up_to(tree)
        out = []
        for leaf, shape, split in zip(leaves, self.shapes, self.split_mask):
            if not split:
                out.append(leaf)
                continue
            out.append(tuple(leaf[tuple(int(i) for i in np.unravel_index(k, shape))]
                             for k in range(math.prod(shape))))
        return tuple(out)

    def join(self, entries):
        """The state pytree from `split`'s form (nested stacks, read back entry by entry)."""
        leaves = []
        for part, shape, split in zip(entries, self.shapes, self.split_mask):
            leaves.append(_stack_nested(list(part), shape) if split else part)
        return jax.tree_util.tree_unflatten(self.treedef, leaves)


def _stack_nested(values, shape):
    if len(shape) == 1:
        return kernels.vector(values)
    if len(shape) == 2:
        return kernels.matrix([values[i * shape[1]:(i + 1) * shape[1]] for i in range(shape[0])])
    stride = math.prod(shape[1:])
    return jnp.stack([_stack_nested(values[i * stride:(i + 1) * stride], shape[1:])
                      for i in range(shape[0])])
