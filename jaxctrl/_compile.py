"""`filter_jit`: jaxctrl's compiled entry points.

Like `equinox.filter_jit` (arrays traced, everything else static), with two differences:

- array arguments that are the same object (a controller's model that is the scenario's
  plant) are passed once, so that inside the trace they are one value (the closed loop then
  recognises the controller's model as the plant, `jaxctrl.simulate.share_plant`);
- `compiler_options=` (a dict of XLA options, e.g. `jaxctrl.compiler_options()`) compiles the
  call ahead of time with them. Options apply to a compilation, so they can take effect only
  on a call that is not inside another transformation; there they are refused with a
  `ValueError` (pass them to your own `jax.jit` instead), never dropped.

Called inside `jit`, `vmap` or `grad`, the function is an ordinary nested `jax.jit`, which
the outer transformation goes through.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

from ._cache import BoundedCache, distinct_leaves
from ._validation import is_concrete

_MAX_EXECUTABLES = 32


def tree_float_dtype(tree):
    """float64 if any floating array leaf of `tree` is float64, else float32 (None: no floats)."""
    dtypes = {jnp.dtype(x.dtype) for x in jax.tree_util.tree_leaves(tree)
              if hasattr(x, "dtype") and jnp.issubdtype(x.dtype, jnp.floating)}
    if not dtypes:
        return None
    return jnp.float64 if jnp.dtype(jnp.float64) in dtypes else jnp.float32


class _Static:
    """The static part of a call's arguments, hashable for `jax.jit`'s static argument, with
    the map from argument leaves to the distinct arrays passed."""

    __slots__ = ("leaves", "treedef", "slots")

    def __init__(self, tree, slots):
        self.leaves, self.treedef = jax.tree_util.tree_flatten(tree)
        self.leaves = tuple(self.leaves)
        self.slots = slots

    def tree(self):
        return jax.tree_util.tree_unflatten(self.treedef, self.leaves)

    def __hash__(self):
        return hash((self.leaves, self.treedef, self.slots))

    def __eq__(self, other):
        return (isinstance(other, _Static) and self.treedef == other.treedef
                and self.leaves == other.leaves and self.slots == other.slots)


def _abstract_key(values):
    return tuple((tuple(jnp.shape(x)), str(jnp.result_type(x)),
                  bool(getattr(x, "weak_type", False))) for x in values)


def filter_jit(fun):
    """`fun` compiled as described in the module docstring."""

    def traced(distinct, static):
        treedef, slots = static.slots
        dynamic = jax.tree_util.tree_unflatten(treedef, [distinct[s] for s in slots])
        return fun(*eqx.combine(dynamic, static.tree()))

    jitted = jax.jit(traced, static_argnums=1)
    executables = BoundedCache(_MAX_EXECUTABLES)

    @functools.wraps(fun)
    def call(*args, compiler_options=None):
        dynamic, static = eqx.partition(args, eqx.is_array)
        leaves, treedef = jax.tree_util.tree_flatten(dynamic)
        distinct, slots = distinct_leaves(leaves)
        spec = _Static(static, (treedef, slots))
        if not compiler_options:
            return jitted(distinct, spec)
        if not is_concrete(distinct):
            raise ValueError(
                f"{fun.__name__}: parameter 'compiler_options' cannot take effect inside jit, "
                "vmap or grad (the outer compilation decides); pass them to your own jax.jit "
                "(jax.jit(f).lower(...).compile(options)) and leave them out here")
        key = (spec, _abstract_key(distinct), tuple(sorted(compiler_options.items())))
        executable = executables.get(key)
        if executable is None:
            executable = jitted.lower(distinct, spec).compile(dict(compiler_options))
            executables.put(key, executable)
        return executable(distinct)

    def cache_size() -> int:
        """How many compilations this function holds (JAX's own cache and the ahead-of-time
        executables)."""
        return jitted._cache_size() + len(executables)

    call.cache_size = cache_size
    return call


def jit_with_options(fun, options=None):
    """`jax.jit(fun)` compiled ahead of time with the XLA `options` (None: XLA's defaults) at
    its first call for each argument structure and shape (`jax.jit`'s own `compiler_options=`
    is newer than the JAX versions jaxctrl supports). Array arguments only."""
    jitted = jax.jit(fun)
    if not options:
        return jitted
    executables = BoundedCache(_MAX_EXECUTABLES)

    @functools.wraps(fun)
    def call(*args):
        leaves, treedef = jax.tree_util.tree_flatten(args)
        key = (treedef, _abstract_key(leaves))
        executable = executables.get(key)
        if executable is None:
            executable = jitted.lower(*args).compile(dict(options))
            executables.put(key, executable)
        return executable(*args)

    return call


def filter_compile(fun, args, options=None):
    """`fun` compiled ahead of time for `args` (arrays traced, the rest static, as
    `equinox.filter_jit`) with the XLA `options`; returns a function of arguments of the
    same structure, shapes and static parts."""
    dynamic, static = eqx.partition(args, eqx.is_array)
    static_leaves, static_def = jax.tree_util.tree_flatten(static)
    spec = _Static(static, ())

    def traced(dyn, static_spec):
        return fun(*eqx.combine(dyn, static_spec.tree()))

    executable = jax.jit(traced, static_argnums=1).lower(dynamic, spec).compile(
        dict(options) if options else None)

    def call(*call_args):
        dyn, _ = eqx.partition(call_args, eqx.is_array)
        return executable(dyn)

    return call
