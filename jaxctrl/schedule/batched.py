"""Many tuning problems of one shape, tuned side by side: levels x population per iteration.

`tune_many(tuner, objectives, keys, n_iters)` runs, for every objective k, exactly the
iterations `tune.run(tuner, objectives[k], keys[k], n_iters, devices=1)` runs (the same key
splits, ask/tell and evaluation), but vmapped over the objectives: one iteration evaluates
every problem's population in one call. Over several devices the problems are split between
them (`jax.shard_map` over the problem axis; problems never communicate). The objectives
must differ in array values only (e.g. the disturbance level of the scenario), not in
structure: they are stacked into one pytree and passed to the compiled loop as arguments.
"""

from __future__ import annotations

import time
from typing import Optional, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

from .._cache import BoundedCache
from ..tune import Box
from ..tune.run import _chunk as _run_chunk
from ..tune.run import _finish as _run_finish
from ..tune.run import _start as _run_start
from .._compile import jit_with_options
from ..tune.batch import fast_paths_of
from ..fast_paths import compiler_options
from ..fast_paths.xla_options import setup_options


_COMPILED = BoundedCache(8)  # signature -> (start, compiled chunk, finish)


def _stack(trees):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *trees)


def _box(objective):
    return Box(lo=objective.search_lo, hi=objective.search_hi, z0=objective.z0)


def _start(tuner, objective, key):
    return _run_start(tuner, _box(objective), key)


def _chunk(tuner, objective, state, k_run, start, n_iters, length):
    """`tune.run`'s own loop on one problem, one device, no progress callback: (state, best)."""
    state, (best, *_) = _run_chunk(tuner, objective, _box(objective), state, k_run, start,
                                      n_iters, length, 1, None)
    return state, best


def tune_many(tuner, objectives: Sequence, keys, n_iters: int, *, devices: Optional[int] = None,
              chunk: Optional[int] = None, progress=None):
    """Best theta (K, d), best cost (K,) and best-so-far history (K, n_iters) of each problem.

    devices: split the problems over the first `devices` devices (default all; padded with
    copies of the last problem to a multiple). chunk: iterations per compiled call (the
    progress callback is called between chunks with (iterations done, n_iters)).
    Returns also the compile and run seconds.
    """
    objectives = list(objectives)
    n = len(objectives)
    n_available = len(jax.devices())
    n_devices = min(n_available if devices is None else int(devices), n)
    if not 1 <= n_devices <= n_available:
        raise ValueError(f"schedule.tune_many: parameter 'devices' must be in 1..{n_available}, got {devices!r}")
    pad = (-n) % n_devices
    stacked = _stack(objectives + [objectives[-1]] * pad)
    keys = jnp.asarray(keys)
    if pad:
        keys = jnp.concatenate([keys, jnp.repeat(keys[-1:], pad, axis=0)])
    n_iters = int(n_iters)
    length = int(min(chunk or n_iters, n_iters))
    dynamic, static = eqx.partition(stacked, eqx.is_array)

    def local_start(dyn, ks):
        return jax.vmap(lambda d, k: _start(tuner, eqx.combine(d, static), k))(dyn, ks)

    def local_chunk(dyn, state, k_run, start):
        return jax.vmap(lambda d, s, k: _chunk(tuner, eqx.combine(d, static), s, k, start, n_iters, length))(
            dyn, state, k_run)

    def local_finish(dyn, state):
        return jax.vmap(lambda d, s: _run_finish(tuner, eqx.combine(d, static), s))(dyn, state)

    if n_devices > 1:
        mesh = Mesh(np.array(jax.devices()[:n_devices]), ("problems",))
        rows = PartitionSpec("problems")
        local_start = jax.shard_map(local_start, mesh=mesh, in_specs=(rows, rows), out_specs=(rows, rows),
                                    check_vma=False)
        local_chunk = jax.shard_map(local_chunk, mesh=mesh, in_specs=(rows, rows, rows, PartitionSpec()),
                                    out_specs=(rows, rows),
                                    check_vma=False)
        local_finish = jax.shard_map(local_finish, mesh=mesh, in_specs=(rows, rows), out_specs=(rows, rows),
                                     check_vma=False)
    fast = fast_paths_of(objectives[0])
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)
    static_leaves, static_def = jax.tree_util.tree_flatten(static)
    signature = (repr(tuner), treedef, tuple((x.shape, x.dtype) for x in leaves), static_def,
                 tuple(static_leaves), n_iters, length, n_devices)
    t0 = time.perf_counter()
    cached = _COMPILED.get(signature)
    if cached is None:
        small = setup_options(objectives[0].dtype, fast)  # the one-off start and finish
        start_fn = jit_with_options(local_start, small)
        finish_fn = jit_with_options(local_finish, small)
        state, k_run = start_fn(dynamic, keys)
        compiled = jax.jit(local_chunk).lower(dynamic, state, k_run, jnp.asarray(0)).compile(
            compiler_options(objectives[0].dtype, fast))
        _COMPILED.put(signature, (start_fn, compiled, finish_fn))
    else:
        start_fn, compiled, finish_fn = cached
        state, k_run = start_fn(dynamic, keys)
    compile_s = time.perf_counter() - t0
    history = np.full((n + pad, n_iters), np.inf)
    t0 = time.perf_counter()
    done = 0
    while done < n_iters:
        state, best = compiled(dynamic, state, k_run, jnp.asarray(done))
        best = np.asarray(best)  # (problems, length)
        stop = min(done + length, n_iters)
        history[:, done:stop] = best[:, :stop - done]
        done = stop
        if progress is not None:
            progress(done, n_iters)
    theta, best_j = finish_fn(dynamic, state)
    run_s = time.perf_counter() - t0
    history = np.minimum.accumulate(history, axis=1)
    return np.asarray(theta)[:n], np.asarray(best_j)[:n], history[:n], compile_s, run_s
