"""Which JAX transformations a rollout is being traced under (read from its tracers), so that
`simulate` can pick loops that the transformation can go through."""

from __future__ import annotations

import jax


def under_reverse_mode(tree) -> bool:
    """Whether `tree` holds values that `jax.grad` (or `jax.vjp`) is differentiating."""
    try:
        from jax._src.interpreters.ad import LinearizeTracer
    except ImportError:  # a JAX without it: no reverse-mode choice
        return False

    def reversed_(x):
        while isinstance(x, jax.core.Tracer):
            if isinstance(x, LinearizeTracer):
                return True
            x = getattr(x, "val", getattr(x, "primal", None))
        return False

    return any(reversed_(x) for x in jax.tree_util.tree_leaves(tree))


def under_forward_mode_only(tree) -> bool:
    """Whether `tree` holds values that `jax.jvp` / `jax.jacfwd` differentiates, with no reverse
    mode around them (then the forward-mode loops are the ones that work)."""
    try:
        from jax._src.interpreters.ad import JVPTracer, LinearizeTracer
    except ImportError:
        return False
    forward = False
    for x in jax.tree_util.tree_leaves(tree):
        while isinstance(x, jax.core.Tracer):
            if isinstance(x, LinearizeTracer):
                return False
            forward = forward or isinstance(x, JVPTracer)
            x = getattr(x, "val", getattr(x, "primal", None))
    return forward


def under_vmap() -> bool:
    """Whether this rollout is traced under `jax.vmap` (a batch of rollouts)."""
    try:
        from jax.extend.core import unsafe_am_i_under_a_vmap_DO_NOT_USE as under_vmap
        return bool(under_vmap())
    except (ImportError, Exception):  # a JAX without it: treat as one rollout
        return False
