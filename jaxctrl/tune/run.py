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
import sys
import time
from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._cache import BoundedCache
from .._compile import filter_compile, filter_jit
from ..fast_paths import compiler_options
from ..fast_paths.xla_options import setup_options
from .. import distributed as _distributed
from . import checkpoint as _checkpoint
from .._validation import check_choice
from ._base import STARTS, AbstractTuner, Box
from .batch import _evaluate, _structure_key, _value_key, fast_paths_of, grad_mode_of
from .constraints import INFEASIBLE
from .function_objective import FunctionObjective
from .objective import Objective, shareable

@dataclasses.dataclass
class TuneResult:
    """What a tuning run found, and what it cost.

    best_params: {param: natural value}; best_theta: the same as an array (order of params);
    best_cost: J at best_theta; history: per iteration "best" (running best cost), "mean"
    (mean finite cost of the batch), "n_diverged", "n_evals" (cumulative) and "wall_s"
    (elapsed, chunk-interpolated); n_evals: objective evaluations (a value-and-gradient counts
    as one); wall_s: run time without compilation; compile_s: compilation time (0 when a
    compiled loop was reused); n_diverged: evaluations that cost +inf; n_infeasible:
    evaluations that broke a constraint (`tune.constraints`, counted apart); devices: devices
    used; step_check: the best point re-run at dt, dt/2 and dt/10 (`tune.step_check`; None
    for a FunctionObjective or with step_check=False); constraints: each constraint's value
    at the best point and whether it holds (`tune.constraints.report`, on the first scenario).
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
    n_infeasible: int = 0
    step_check: Optional[dict] = None
    constraints: Optional[dict] = None

    def as_dict(self) -> dict:
        out = dict(best_cost=self.best_cost, best_params=self.best_params,
                   history={k: np.asarray(v).tolist() for k, v in self.history.items()},
                   n_evals=self.n_evals, wall_s=self.wall_s, compile_s=self.compile_s,
                   n_diverged=self.n_diverged, n_infeasible=self.n_infeasible,
                   devices=self.devices)
        if self.step_check is not None:
            out["step_check"] = self.step_check
        if self.constraints is not None:
            out["constraints"] = self.constraints
        return out

    def to_pandas(self):
        """The history as a pandas DataFrame, one row per iteration (needs pandas)."""
        from ..tabular import history_records, to_pandas

        return to_pandas(history_records(self), "TuneResult.to_pandas").set_index("iteration")


class _ProgressChannel:
    """Where a compiled loop's host callback sends (iteration, best cost): one per compiled
    loop, kept with it; `run` connects its sink for the duration of the run."""

    def __init__(self):
        self.sink = None

    def __call__(self, i, best):
        if self.sink is not None:
            self.sink(int(i), float(best))


def _chunk(tuner, objective, box, state, key, start, n_iters, length, n_devices, channel,
           replicated=None):
    def body(state, j):
        i = start + j

        def step(state):
            k_ask, k_tell = jax.random.split(jax.random.fold_in(key, i))
            z, state = tuner.ask(k_ask, state, box)
            costs, grads = _evaluate(objective, z, n_devices, grad_mode_of(tuner, z.shape[1]))
            state = tuner.tell(k_tell, state, box, z, costs, grads)
            best = tuner.best(state)[1]
            finite = jnp.isfinite(costs)
            feasible = finite & (costs < INFEASIBLE)
            count = jnp.sum(feasible)
            mean = jnp.where(count > 0, jnp.sum(jnp.where(feasible, costs, 0.0)) / jnp.maximum(count, 1), jnp.inf)
            if channel is not None:  # a host callback makes the executable uncacheable on disk
                jax.debug.callback(channel, i, best)
            return state, (best, mean, jnp.sum(~finite).astype(jnp.int32),
                           jnp.sum(finite & ~feasible).astype(jnp.int32))

        def skip(state):
            inf = jnp.array(jnp.inf, box.lo.dtype)
            zero = jnp.zeros((), jnp.int32)
            return state, (inf, inf, zero, zero)

        return lax.cond(i < n_iters, step, skip, state)

    out = lax.scan(body, state, jnp.arange(length))
    if replicated is not None:  # several processes: every one holds the whole state
        out = lax.with_sharding_constraint(out, replicated)
    return out


_COMPILED = BoundedCache(16)  # signature -> (compiled loop, its progress channel)



def _compiled_chunk(objective, args, length, n_devices, report, replicated=None, shared=False):
    """The compiled chunk for this objective and these argument shapes, its progress channel
    (None without `report`), and the seconds spent compiling it.

    By default the objective is closed over, so its arrays (plant parameters, reference,
    untuned gains, disturbance) are compile-time constants that XLA folds into the step
    (faster per particle-step than passing them as arguments; benchmarks/README.md): a
    compiled loop is specific to one objective's values, and the persistent compilation cache
    serves a repeated command, whose values are the same. `shared=True` passes the objective's
    arrays as arguments instead: one compiled loop serves every objective of the same
    structure (another disturbance level, other plant parameters or untuned gains, another
    integral criterion: `objective.shareable`).
    """
    if shared:  # the criterion as data too: IATE, ISE, ISTE ... share the loop
        objective = shareable(objective)
    dynamic, static = eqx.partition(args, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)
    signature = (treedef, tuple((x.shape, x.dtype) for x in leaves),
                 tuple(jax.tree_util.tree_leaves(static)), jax.tree_util.tree_structure(static),
                 ("shared", _structure_key(objective)) if shared else _value_key(objective),
                 length, n_devices, report, replicated)
    obj_arrays, obj_static = eqx.partition(objective, eqx.is_array)
    cached = _COMPILED.get(signature)
    if cached is None:
        channel = _ProgressChannel() if report else None

        def chunk(tuner, box, state, key, start, n_iters, arrays=None):
            obj = objective if arrays is None else eqx.combine(arrays, obj_static)
            return _chunk(tuner, obj, box, state, key, start, n_iters, length, n_devices,
                          channel, replicated)

        t0 = time.perf_counter()
        compiled = filter_compile(chunk, args + ((obj_arrays,) if shared else ()),
                                  compiler_options(getattr(objective, "dtype", None),
                                                   fast_paths_of(objective)))
        _COMPILED.put(signature, (compiled, channel))
        spent = time.perf_counter() - t0
    else:
        (compiled, channel), spent = cached, 0.0
    if shared:  # this objective's values, bound to the shared loop
        return (lambda *a: compiled(*a, obj_arrays)), channel, spent
    return compiled, channel, spent


@filter_jit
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
        progress_every: Optional[int] = None, step_check: bool = True,
        share_compiled: bool = False, start: str = "defaults") -> TuneResult:
    """Run `tuner` on `objective` for `n_iters` iterations (population_size evaluations each).

    checkpoint: a file written atomically every `checkpoint_every` iterations (default 10;
        tuner state, key, history; no pickle: `jaxctrl.tune.checkpoint`); with `resume=True`
        the checkpoint of the same run (it must exist) continues it, reaching exactly the
        result of an uninterrupted run. Without a checkpoint
        the whole run is one compiled `lax.scan` (unless `checkpoint_every` splits it).
    devices: shard the population over the first `devices` devices (default: all).
    progress: True (a tqdm bar), False, a function (iteration, best_cost), or None (a bar when
        stderr is a terminal). It is reported from inside the compiled loop by a host
        callback, unless `progress_every` is given: then the loop runs in chunks of that many
        iterations and reports between them, with no callback inside, so that the compiled
        loop can be stored in JAX's persistent compilation cache (executables with host
        callbacks are not).
    step_check: re-run the best point at dt, dt/2 and dt/10 (`tune.step_check`) into
        `result.step_check` (an `Objective` only; three more rollouts, each compiled once).
    share_compiled: pass the objective's arrays (scenario, plant, untuned gains) to the compiled
        loop as arguments, so that objectives differing only in those values (disturbance
        levels, plants, horizons of equal step count) share one compilation; by default they
        are constants folded into the loop (each step faster, one compilation per objective).
    start: "defaults" (the objective's starting gains are the first candidate) or "random" (a
        point of the box drawn from `key` instead: fair comparisons of tuners and seeds).
    """
    if not isinstance(tuner, AbstractTuner):
        raise ValueError(f"tune.run: parameter 'tuner' must be a jaxctrl tuner, got {type(tuner).__name__}")
    if not isinstance(objective, (Objective, FunctionObjective)):
        raise ValueError("tune.run: parameter 'objective' must come from jaxctrl.tune.objective "
                         f"(or be a FunctionObjective), got {type(objective).__name__}")
    if getattr(objective, "n_costs", 1) > 1:
        raise ValueError(f"tune.run: the objective has {objective.n_costs} costs "
                         f"{list(objective.cost_names)}; a front of several costs comes from "
                         "tune.pareto")
    if not isinstance(n_iters, (int, np.integer)) or n_iters < 1:
        raise ValueError(f"tune.run: parameter 'n_iters' must be an integer >= 1, got {n_iters!r}")
    check_choice("tune.run", "start", start, STARTS)
    if progress_every is not None and (not isinstance(progress_every, (int, np.integer)) or progress_every < 1):
        raise ValueError(f"tune.run: parameter 'progress_every' must be an integer >= 1, got {progress_every!r}")
    if checkpoint_every is None:
        checkpoint_every = 10 if checkpoint else n_iters
    if progress_every is not None:
        checkpoint_every = min(checkpoint_every, progress_every)
    if not isinstance(checkpoint_every, (int, np.integer)) or checkpoint_every < 1:
        raise ValueError(f"tune.run: parameter 'checkpoint_every' must be an integer >= 1, got {checkpoint_every!r}")
    if resume and not (checkpoint and os.path.isfile(checkpoint)):
        raise ValueError(f"tune.run: resume=True but checkpoint {checkpoint!r} does not exist "
                         "(drop resume to start afresh)")
    n_available = len(jax.devices())
    n_devices = n_available if devices is None else int(devices)
    if not 1 <= n_devices <= n_available:
        raise ValueError(f"tune.run: parameter 'devices' must be in 1..{n_available}, got {devices!r}")
    multi = _distributed.is_multiprocess()
    if multi and n_devices != n_available:
        raise ValueError(f"tune.run: with {jax.process_count()} processes the population is sharded "
                         f"over all {n_available} devices; parameter 'devices' must be None")
    n_iters = int(n_iters)
    length = int(min(checkpoint_every, n_iters))
    key = key if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else jax.random.wrap_key_data(key)
    key_data = np.asarray(jax.random.key_data(key))
    signature = _signature(tuner, objective, n_iters, key_data) + ("" if start == "defaults" else start)

    box = Box(lo=objective.search_lo, hi=objective.search_hi, z0=objective.z0).started(start, key)
    state, k_run = _start(tuner, box, key, compiler_options=setup_options(
        getattr(objective, "dtype", None), fast_paths_of(objective)))
    population = tuner.population_size(objective.dim)
    hist = {k: np.full(n_iters, np.inf) for k in ("best", "mean", "wall_s")}
    hist["n_diverged"] = np.zeros(n_iters, dtype=np.int64)
    hist["n_infeasible"] = np.zeros(n_iters, dtype=np.int64)
    next_iter, elapsed, compile_s = 0, 0.0, 0.0
    if checkpoint and resume:
        header, saved, hist = _checkpoint.load(checkpoint, signature, state, n_iters)
        state = jax.tree_util.tree_map(jnp.asarray, saved)
        next_iter, elapsed = header["next_iter"], header["elapsed_s"]
        compile_s = header["compile_s"]

    args = (tuner, box, state, k_run, jnp.asarray(0), jnp.asarray(n_iters))
    replicated = None
    if multi:  # the same values in every process, as global arrays over all devices
        devices_used = jax.devices()[:n_devices]
        replicated = _distributed.replicated(devices_used)
        args = _distributed.replicate(args, devices_used)
        tuner, box, state, k_run = args[:4]
    sink, bar = _progress_sink(progress, n_iters, tuner.name)
    report = sink is not None and progress_every is None
    channel = None
    if next_iter < n_iters:  # a finished checkpoint needs no compiled loop
        compiled, channel, spent = _compiled_chunk(objective, args, length, n_devices, report,
                                                   replicated, shared=bool(share_compiled))
        compile_s += spent
    if channel is not None:
        channel.sink = sink
    try:
        while next_iter < n_iters:
            t0 = time.perf_counter()
            counters = (jnp.asarray(next_iter), jnp.asarray(n_iters))
            if multi:
                counters = _distributed.replicate(counters, devices_used)
            state, (best, mean, n_div, n_inf) = compiled(tuner, box, state, k_run, *counters)
            jax.block_until_ready(state)
            jax.effects_barrier()
            dt = time.perf_counter() - t0
            stop = min(next_iter + length, n_iters)
            count = stop - next_iter
            hist["best"][next_iter:stop] = np.asarray(best)[:count]
            hist["mean"][next_iter:stop] = np.asarray(mean)[:count]
            hist["n_diverged"][next_iter:stop] = np.asarray(n_div)[:count]
            hist["n_infeasible"][next_iter:stop] = np.asarray(n_inf)[:count]
            hist["wall_s"][next_iter:stop] = elapsed + dt * np.arange(1, count + 1) / count
            elapsed += dt
            next_iter = stop
            if sink is not None and not report:
                sink(next_iter - 1, float(np.min(hist["best"][:next_iter])))
            if checkpoint:
                _checkpoint.save(checkpoint, signature=signature, next_iter=next_iter,
                                 elapsed_s=elapsed, compile_s=compile_s, history=hist, state=state)
    finally:
        if channel is not None:
            channel.sink = None
        if bar is not None:
            bar.close()
    if multi:  # the result on this process's own device
        tuner, state = _distributed.to_host((tuner, state))
    theta, best_j = (np.asarray(x) for x in _finish(tuner, objective, state))
    hist["n_evals"] = population * np.arange(1, n_iters + 1)
    checked, limits = None, None
    if isinstance(objective, Objective) and np.all(np.isfinite(theta)):
        if step_check:
            from .step_check import step_check as _step_check

            checked = _step_check(objective, theta)
        if objective.constraints:
            from .constraints import report
            from .tracking import first_trajectory

            limits = report(objective.constraints, first_trajectory(objective, theta))
    return TuneResult(
        tuner=tuner.name, best_params=objective.named(theta), best_theta=theta,
        best_cost=float(best_j), history=hist, n_evals=population * n_iters, wall_s=elapsed,
        compile_s=compile_s, n_diverged=int(hist["n_diverged"].sum()), devices=n_devices,
        n_infeasible=int(hist["n_infeasible"].sum()), step_check=checked, constraints=limits)
