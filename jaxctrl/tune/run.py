"""`run(tuner, objective, key, n_iters)`: the compiled tuning loop.

Each iteration is ask -> one vmapped evaluation of the whole population (value and gradient
for gradient tuners) -> tell, inside a `lax.scan` compiled once per (tuner, objective) shape.
With a checkpoint file the scan runs in chunks of `checkpoint_every` iterations (without one,
the whole run is one scan); iteration i draws its randomness
from `fold_in(key, i)`, so a run split into chunks, or stopped and resumed from a checkpoint,
computes exactly what an uninterrupted run computes. Progress is reported from inside the
compiled loop through a host callback. The population axis is sharded over `devices`
(default: every device JAX sees) with `jax.sharding`; padding rows repeat the first point and
are dropped before the tuner sees the costs.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import sys
import tempfile
import time
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.sharding import Mesh, PartitionSpec

from .._compile import compiler_options, filter_jit, setup_options
from .._validation import check_choice
from ._base import AbstractTuner, Box
from .objective import FunctionObjective, Objective

_FORMAT = 1


@dataclasses.dataclass
class TuneResult:
    """What a tuning run found, and what it cost.

    best_params: {param: natural value}; best_theta: the same as an array (order of params);
    best_cost: J at best_theta; history: per iteration "best" (running best cost), "mean"
    (mean finite cost of the batch), "n_diverged", "n_evals" (cumulative) and "wall_s"
    (elapsed, chunk-interpolated); n_evals: objective evaluations (a value-and-gradient counts
    as one); wall_s: run time without compilation; compile_s: compilation time (0 when a
    compiled loop was reused); n_diverged: evaluations that cost +inf; devices: devices used.
    """

    tuner: str
    best_params: dict
    best_theta: np.ndarray
    best_cost: float
    history: dict
    n_evals: int
    wall_s: float
    compile_s: float
    n_diverged: int
    devices: int

    def as_dict(self) -> dict:
        return dict(best_cost=self.best_cost, best_params=self.best_params,
                    history={k: np.asarray(v).tolist() for k, v in self.history.items()},
                    n_evals=self.n_evals, wall_s=self.wall_s, compile_s=self.compile_s,
                    n_diverged=self.n_diverged, devices=self.devices)


_SINK = [None]  # the active progress reporter (host side)


def _report(i, best):
    sink = _SINK[0]
    if sink is not None:
        sink(int(i), float(best))


# XLA's CPU loops run 8 float64 (AVX-512) lanes at a time and the leftover rows one by one, so
# a per-device batch just short of a multiple of 8 costs more than the multiple: measured on the
# 2-DOF arm (PIDSMCB, 2 devices) 8.2 us per step for 30 particles, 5.9-6.4 us for 32
_LANES = 8


def _padded_rows(population, n_devices, evaluation_only):
    """Rows to evaluate: a multiple of the device count, and for plain evaluation each device's
    share rounded up to a multiple of `_LANES` when that adds at most half a vector of rows
    (a share of 9 stays 9: seven padded rows would cost more than one leftover row)."""
    rows = -(-population // n_devices)
    if evaluation_only and rows % _LANES >= _LANES // 2:
        rows += _LANES - rows % _LANES
    return rows * n_devices


def _forward_values_and_gradients(f):
    """zs (P, d) -> (f(zs) (P,), df/dz (P, d)) by forward mode: one tangent per coordinate.

    The tangent axis is the outermost batch axis, (d, P, ...) arrays beside the primal
    (P, ...) ones, so each primal value broadcasts along the major axis and the tangent loops
    run over contiguous rows. With the tangent axis inside the row axis, (P, d, ...), every
    broadcast strides: measured on pidsmcb (5 s), 64 rows took 13.5 -> 6.6 rollouts per
    value-and-gradient for 5 gains and 24.6 -> 11.1 for 10 (same values; 1 row unchanged).
    """
    def values_and_gradients(zs):
        d = zs.shape[1]
        basis = jnp.broadcast_to(jnp.eye(d, dtype=zs.dtype)[:, None, :], (d,) + zs.shape)
        per_row = jax.vmap(f)
        values, tangents = jax.vmap(lambda v: jax.jvp(per_row, (zs,), (v,)),
                                    out_axes=(None, 0))(basis)
        return values, tangents.T

    return values_and_gradients


def _evaluate(objective, z, n_devices, grad_mode=None):
    """Costs (and, with grad_mode "forward"/"reverse", gradients) of the rows of z.

    Over several devices, each evaluates its own slice of the population (`jax.shard_map`):
    the rollouts never communicate, and a manual region spares XLA's sharding propagation
    the whole rollout (measured: 1.0 s of a 3.3 s compile of a PSO loop with 2 devices).
    """
    population = z.shape[0]
    pad = _padded_rows(population, n_devices, grad_mode is None) - population
    if pad:
        z = jnp.concatenate([z, jnp.repeat(z[:1], pad, axis=0)])
    f = objective.search_cost
    if grad_mode is None:
        local = lambda zz: (jax.vmap(f)(zz),)  # noqa: E731
    elif grad_mode == "forward":
        if isinstance(objective, Objective):  # diffrax's stage loop in its jvp-able form
            f = dataclasses.replace(objective, autodiff="forward").search_cost
        local = _forward_values_and_gradients(f)
    else:
        local = jax.vmap(jax.value_and_grad(f))
    if n_devices > 1:
        mesh = Mesh(np.array(jax.devices()[:n_devices]), ("population",))
        rows = PartitionSpec("population")
        n_out = 1 if grad_mode is None else 2
        # check_vma=False: a rollout's initial state is the same on every device and its
        # carry becomes device-varying in the loop, which the check would reject
        local = jax.shard_map(local, mesh=mesh, in_specs=rows, out_specs=(rows,) * n_out,
                              check_vma=False)
    out = local(z)
    costs = out[0][:population]
    return costs, (None if grad_mode is None else out[1][:population])


def _chunk(tuner, objective, box, state, key, start, n_iters, length, n_devices, report):
    def body(state, j):
        i = start + j

        def step(state):
            k_ask, k_tell = jax.random.split(jax.random.fold_in(key, i))
            z, state = tuner.ask(k_ask, state, box)
            costs, grads = _evaluate(objective, z, n_devices, _grad_mode(tuner, z.shape[1]))
            state = tuner.tell(k_tell, state, box, z, costs, grads)
            best = tuner.best(state)[1]
            finite = jnp.isfinite(costs)
            count = jnp.sum(finite)
            mean = jnp.where(count > 0, jnp.sum(jnp.where(finite, costs, 0.0)) / jnp.maximum(count, 1), jnp.inf)
            if report:  # a host callback makes the executable uncacheable on disk
                jax.debug.callback(_report, i, best)
            return state, (best, mean, jnp.sum(~finite).astype(jnp.int32))

        def skip(state):
            inf = jnp.array(jnp.inf, box.lo.dtype)
            return state, (inf, inf, jnp.zeros((), jnp.int32))

        return lax.cond(i < n_iters, step, skip, state)

    return lax.scan(body, state, jnp.arange(length))


_COMPILED: dict = {}


def _grad_mode(tuner, dim):
    if not tuner.needs_grad:
        return None
    mode = getattr(tuner, "mode", "reverse")
    return auto_mode(dim) if mode == "auto" else mode


def auto_mode(dim):
    """The autodiff mode "auto" picks for `dim` gains: forward up to `FORWARD_MAX_GAINS`,
    reverse above."""
    return "forward" if dim <= FORWARD_MAX_GAINS else "reverse"


# Forward mode costs about one extra rollout per gain, reverse mode a constant 11-20 rollouts
# (checkpointed adjoint). Measured on pidsmcb (5 s, one device) in rollouts per value-and-gradient,
# forward / reverse: 5 gains 4.3 / 14.2 (2 starts), 6.0 / 18.4 (4), 8.2 / 20.3 (16);
# 10 gains 8.8 / 18.9 (4 starts), 14.5 / 18.5 (16), 11.8 / 11.1 (64).
FORWARD_MAX_GAINS = 10


_BATCH_COSTS: dict = {}


def _compile(lowered, objective):
    """Compile with jaxctrl's XLA options for the objective's dtype (see `jaxctrl._compile`)."""
    return lowered.compile(compiler_options(getattr(objective, "dtype", None)))


def compiled_batch_costs(objective, z, n_devices):
    """The compiled batch evaluation z (N, d) -> costs (N,) and the seconds spent compiling it
    (0 when cached), with the objective's arrays as constants as in the tuning loop; one per
    objective, batch shape and device count."""
    return _compiled_batch(objective, z, n_devices, None)


def compiled_batch_gradients(objective, z, n_devices, mode):
    """Like `compiled_batch_costs`, for z (N, d) -> (costs (N,), dJ/dz (N, d)) in `mode`
    ("forward" or "reverse"), the evaluation a gradient tuner's iteration makes."""
    return _compiled_batch(objective, z, n_devices, mode)


def _compiled_batch(objective, z, n_devices, grad_mode):
    signature = (_value_key(objective), z.shape, str(z.dtype), n_devices, grad_mode)
    if signature in _BATCH_COSTS:
        return _BATCH_COSTS[signature], 0.0
    t0 = time.perf_counter()
    if grad_mode is None:
        fun = lambda zz: _evaluate(objective, zz, n_devices)[0]  # noqa: E731
    else:
        fun = lambda zz: _evaluate(objective, zz, n_devices, grad_mode)  # noqa: E731
    compiled = _compile(jax.jit(fun).lower(z), objective)
    _BATCH_COSTS[signature] = compiled
    return compiled, time.perf_counter() - t0


def _batch_costs(objective, z, n_devices):
    return compiled_batch_costs(objective, z, n_devices)[0](z)


def _check_batch(owner, objective, theta):
    theta = jnp.asarray(theta)
    if theta.ndim != 2 or theta.shape[1] != objective.dim:
        raise ValueError(f"{owner}: parameter 'theta' must have shape (N, {objective.dim}), "
                         f"got {tuple(theta.shape)}")
    return theta


def evaluate(objective, theta, devices: Optional[int] = None):
    """Costs of a batch of natural gain vectors theta (N, d) in one compiled, vmapped call,
    sharded over `devices` (default: all) like a tuner's population: a gain sweep."""
    theta = _check_batch("tune.evaluate", objective, theta)
    n_devices = len(jax.devices()) if devices is None else int(devices)
    return _batch_costs(objective, objective.encode(theta), n_devices)


def gradients(objective, theta, mode: str = "auto", devices: Optional[int] = None):
    """Costs and gradients dJ/dz of a batch of natural gain vectors theta (N, d), z the search
    coordinates (log gains where positive: dJ/dz = theta dJ/dtheta there), in one compiled
    call through the solver, as a `Gradient` tuner's iteration computes them.

    mode: "forward" (one tangent per gain), "reverse" (checkpointed adjoint), or "auto"
    (forward up to 10 gains, as `Gradient(mode="auto")`). Returns (costs (N,), grads (N, d)).
    """
    theta = _check_batch("tune.gradients", objective, theta)
    check_choice("tune.gradients", "mode", mode, ("auto", "forward", "reverse"))
    mode = auto_mode(objective.dim) if mode == "auto" else mode
    n_devices = len(jax.devices()) if devices is None else int(devices)
    z = objective.encode(theta)
    return compiled_batch_gradients(objective, z, n_devices, mode)[0](z)


def _value_key(tree):
    """A hashable key of a pytree's structure, static parts and array values."""
    dynamic, static = eqx.partition(tree, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)
    return (treedef, tuple((x.shape, str(x.dtype), np.asarray(x).tobytes()) for x in leaves),
            tuple(jax.tree_util.tree_leaves(static)), jax.tree_util.tree_structure(static))


def _compiled_chunk(objective, args, length, n_devices, report):
    """The compiled chunk for this objective and these argument shapes, and the seconds spent
    compiling it.

    The objective is closed over, so its arrays (plant parameters, reference, untuned gains)
    are compile-time constants that XLA folds into the step: measured 1.5x faster per
    particle-step than passing them as arguments (2-DOF arm, PIDSMCB). A compiled loop is
    therefore specific to one objective's values; the persistent compilation cache still
    serves a repeated command, whose values are the same.
    """
    dynamic, static = eqx.partition(args, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)
    signature = (treedef, tuple((x.shape, x.dtype) for x in leaves),
                 tuple(jax.tree_util.tree_leaves(static)),
                 jax.tree_util.tree_structure(static), _value_key(objective), length,
                 n_devices, report)
    if signature in _COMPILED:
        return _COMPILED[signature], 0.0

    def chunk(tuner, box, state, key, start, n_iters):
        return _chunk(tuner, objective, box, state, key, start, n_iters, length, n_devices, report)

    t0 = time.perf_counter()
    compiled = _compile(eqx.filter_jit(chunk).lower(*args), objective)
    _COMPILED[signature] = compiled
    return compiled, time.perf_counter() - t0


@filter_jit(options=setup_options)
def _start(tuner, box, key):
    """The tuner's first state and the loop's key, in one small compiled call (op by op, the
    first run in a process compiled every operation on its own: ~1 s)."""
    k_init, k_run = jax.random.split(key)
    return tuner.init(k_init, box), k_run


@eqx.filter_jit
def _finish(tuner, objective, state):
    """The best natural gains and their cost."""
    best_z, best_j = tuner.best(state)
    return objective.decode(best_z), best_j


def _signature(tuner, objective, n_iters, key_data) -> str:
    return repr((repr(tuner), objective.describe(), int(n_iters), np.asarray(key_data).tolist()))


def _save(path, payload):
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".ckpt-")
    with os.fdopen(fd, "wb") as fh:
        pickle.dump(payload, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)  # atomic: a reader sees the old or the new checkpoint, never half


def _load(path, signature):
    with open(path, "rb") as fh:
        payload = pickle.load(fh)
    if payload.get("format") != _FORMAT or payload.get("signature") != signature:
        raise ValueError(f"tune.run: checkpoint {path!r} was written by a different run "
                         "(tuner, objective, seed or iterations differ); remove it or drop resume")
    return payload


def _progress_sink(progress, n_iters, label):
    if progress is None:
        progress = sys.stderr.isatty()
    if callable(progress):
        return progress, None
    if not progress:
        return None, None
    from tqdm.auto import tqdm

    bar = tqdm(total=n_iters, desc=label, unit="it", leave=False)

    def sink(i, best):
        bar.n = i + 1
        bar.set_postfix_str(f"best {best:.4g}", refresh=False)
        bar.refresh()

    return sink, bar


def run(tuner: AbstractTuner, objective: Objective, key, n_iters: int, *,
        checkpoint: Optional[str] = None, checkpoint_every: Optional[int] = None, resume: bool = False,
        devices: Optional[int] = None, progress=None,
        progress_every: Optional[int] = None) -> TuneResult:
    """Run `tuner` on `objective` for `n_iters` iterations (population_size evaluations each).

    checkpoint: a file written atomically every `checkpoint_every` iterations (default 10;
        tuner state, key, history); with `resume=True` an existing checkpoint of the same run
        continues it, reaching exactly the result of an uninterrupted run. Without a checkpoint
        the whole run is one compiled `lax.scan` (unless `checkpoint_every` splits it).
    devices: shard the population over the first `devices` devices (default: all).
    progress: True (a tqdm bar), False, a function (iteration, best_cost), or None (a bar when
        stderr is a terminal). It is reported from inside the compiled loop by a host
        callback, unless `progress_every` is given: then the loop runs in chunks of that many
        iterations and reports between them, with no callback inside, so that the compiled
        loop can be stored in JAX's persistent compilation cache (executables with host
        callbacks are not).
    """
    if not isinstance(tuner, AbstractTuner):
        raise ValueError(f"tune.run: parameter 'tuner' must be a jaxctrl tuner, got {type(tuner).__name__}")
    if not isinstance(objective, (Objective, FunctionObjective)):
        raise ValueError("tune.run: parameter 'objective' must come from jaxctrl.tune.objective "
                         f"(or be a FunctionObjective), got {type(objective).__name__}")
    if not isinstance(n_iters, (int, np.integer)) or n_iters < 1:
        raise ValueError(f"tune.run: parameter 'n_iters' must be an integer >= 1, got {n_iters!r}")
    if progress_every is not None and (not isinstance(progress_every, (int, np.integer)) or progress_every < 1):
        raise ValueError(f"tune.run: parameter 'progress_every' must be an integer >= 1, got {progress_every!r}")
    if checkpoint_every is None:
        checkpoint_every = 10 if checkpoint else n_iters
    if progress_every is not None:
        checkpoint_every = min(checkpoint_every, progress_every)
    if not isinstance(checkpoint_every, (int, np.integer)) or checkpoint_every < 1:
        raise ValueError(f"tune.run: parameter 'checkpoint_every' must be an integer >= 1, got {checkpoint_every!r}")
    n_available = len(jax.devices())
    n_devices = n_available if devices is None else int(devices)
    if not 1 <= n_devices <= n_available:
        raise ValueError(f"tune.run: parameter 'devices' must be in 1..{n_available}, got {devices!r}")
    n_iters = int(n_iters)
    length = int(min(checkpoint_every, n_iters))
    key = key if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else jax.random.wrap_key_data(key)
    key_data = np.asarray(jax.random.key_data(key))
    signature = _signature(tuner, objective, n_iters, key_data)

    box = Box(lo=objective.search_lo, hi=objective.search_hi, z0=objective.z0)
    state, k_run = _start(tuner, box, key)
    population = tuner.population_size(objective.dim)
    hist = {k: np.full(n_iters, np.inf) for k in ("best", "mean", "wall_s")}
    hist["n_diverged"] = np.zeros(n_iters, dtype=np.int64)
    next_iter, elapsed, compile_s = 0, 0.0, 0.0
    if checkpoint and resume and os.path.exists(checkpoint):
        payload = _load(checkpoint, signature)
        treedef = jax.tree_util.tree_structure(state)
        state = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(x) for x in payload["state"]])
        hist = {k: np.asarray(v).copy() for k, v in payload["history"].items()}
        next_iter, elapsed = payload["next_iter"], payload["elapsed_s"]
        compile_s = payload["compile_s"]

    args = (tuner, box, state, k_run, jnp.asarray(0), jnp.asarray(n_iters))
    sink, bar = _progress_sink(progress, n_iters, tuner.name)
    report = sink is not None and progress_every is None
    if next_iter < n_iters:  # a finished checkpoint needs no compiled loop
        compiled, spent = _compiled_chunk(objective, args, length, n_devices, report)
        compile_s += spent
    _SINK[0] = sink if report else None
    try:
        while next_iter < n_iters:
            t0 = time.perf_counter()
            state, (best, mean, n_div) = compiled(tuner, box, state, k_run,
                                                  jnp.asarray(next_iter), jnp.asarray(n_iters))
            jax.block_until_ready(state)
            jax.effects_barrier()
            dt = time.perf_counter() - t0
            stop = min(next_iter + length, n_iters)
            count = stop - next_iter
            hist["best"][next_iter:stop] = np.asarray(best)[:count]
            hist["mean"][next_iter:stop] = np.asarray(mean)[:count]
            hist["n_diverged"][next_iter:stop] = np.asarray(n_div)[:count]
            hist["wall_s"][next_iter:stop] = elapsed + dt * np.arange(1, count + 1) / count
            elapsed += dt
            next_iter = stop
            if sink is not None and not report:
                sink(next_iter - 1, float(np.min(hist["best"][:next_iter])))
            if checkpoint:
                _save(checkpoint, dict(
                    format=_FORMAT, signature=signature, next_iter=next_iter, elapsed_s=elapsed,
                    compile_s=compile_s, history=hist,
                    state=[np.asarray(x) for x in jax.tree_util.tree_leaves(state)]))
    finally:
        _SINK[0] = None
        if bar is not None:
            bar.close()
    theta, best_j = (np.asarray(x) for x in _finish(tuner, objective, state))
    hist["n_evals"] = population * np.arange(1, n_iters + 1)
    return TuneResult(
        tuner=tuner.name, best_params=objective.named(theta), best_theta=theta,
        best_cost=float(best_j), history=hist, n_evals=population * n_iters, wall_s=elapsed,
        compile_s=compile_s, n_diverged=int(hist["n_diverged"].sum()), devices=n_devices)
