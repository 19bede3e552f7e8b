"""K copies of a tuner in one compiled loop: every copy's population in one evaluation.

The copies differ by their key (`run_repeats`: K seeds, for medians and rank tests over
seeds) or by what they minimise (`pareto`: one weight vector each). Every iteration asks all K
populations (the tuner's `ask`/`tell` vmapped over the copies), evaluates the K x P points in
one vmapped (and sharded) call of the objective, and tells each copy its own costs: one
rollout batch of K x P instead of K batches of P, and one compilation instead of K runs.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._validation import check_choice
from ._base import STARTS, AbstractTuner, Box
from .._cache import BoundedCache
from .batch import _evaluate, _structure_key, grad_mode_of
from .objective import shareable

_COMPILED = BoundedCache(8)  # shared loops: structure -> compiled



def vmapped_tuners(objective, tuner: AbstractTuner, keys, n_iters: int,
                   scalarise: Optional[Callable] = None, extra=None, devices: int = 1,
                   start: str = "defaults", share_compiled: bool = False):
    """Run K = len(keys) copies of `tuner` on `objective` for `n_iters` iterations.

    scalarise(costs (P, ...), extra_k) -> (P,): copy k's costs from the objective's values
    (default: the values themselves); `extra` (K, ...) its per-copy argument. Returns
    (states, z (n_iters, K, P, d), values (n_iters, K, P, ...), compile_s, wall_s).
    start: as `tune.run`'s ("random": copy k starts at a point drawn from its own key).
    share_compiled: as `tune.run`'s (the objective's arrays are arguments; objectives of one
    structure share the compiled loop, kept in a small cache).
    """
    if share_compiled and scalarise is None:  # the criterion as data too (`shareable`)
        objective = shareable(objective)
    box = Box(lo=objective.search_lo, hi=objective.search_hi, z0=objective.z0)
    k = keys.shape[0]
    extra = jnp.zeros((k,)) if extra is None else extra
    mode = grad_mode_of(tuner, objective.dim)
    if mode is not None and scalarise is not None:
        raise ValueError("tune: a gradient tuner needs the objective's own scalar cost")

    obj_arrays, obj_static = eqx.partition(objective, eqx.is_array)

    def run(tuner, box, keys, extra, arrays=None):
        objective_ = objective if arrays is None else eqx.combine(arrays, obj_static)
        # the keys as `tune.run` uses them: copy k computes what tune.run(key_k) computes
        def first(key):
            k_init, k_run = jax.random.split(key)
            return tuner.init(k_init, box.started(start, key)), k_run

        states, k_runs = jax.vmap(first)(keys)

        def body(states, i):
            split = jax.vmap(lambda kr: jax.random.split(jax.random.fold_in(kr, i)))(k_runs)
            k_ask, k_tell = split[:, 0], split[:, 1]
            z, states = jax.vmap(lambda kk, s: tuner.ask(kk, s, box))(k_ask, states)
            n_k, n_p, d = z.shape
            values, grads = _evaluate(objective_, z.reshape(n_k * n_p, d), devices, mode)
            values = values.reshape((n_k, n_p) + values.shape[1:])
            grads = None if grads is None else grads.reshape(n_k, n_p, d)
            costs = values if scalarise is None else jax.vmap(scalarise)(values, extra)
            if grads is None:
                states = jax.vmap(lambda kk, s, zz, c: tuner.tell(kk, s, box, zz, c))(
                    k_tell, states, z, costs)
            else:
                states = jax.vmap(lambda kk, s, zz, c, g: tuner.tell(kk, s, box, zz, c, g))(
                    k_tell, states, z, costs, grads)
            return states, (z, values)

        return lax.scan(body, states, jnp.arange(n_iters))

    t0 = time.perf_counter()
    args = (tuner, box, keys, extra) + ((obj_arrays,) if share_compiled else ())
    signature = None
    if share_compiled and scalarise is None:
        signature = (_structure_key(objective), _structure_key(args[:4]), n_iters, devices, mode,
                     start)
    compiled = None if signature is None else _COMPILED.get(signature)
    if compiled is None:
        compiled = eqx.filter_jit(run).lower(*args).compile()
        if signature is not None:
            _COMPILED.put(signature, compiled)
    t1 = time.perf_counter()
    states, (zs, values) = jax.block_until_ready(compiled(*args))
    return states, zs, values, t1 - t0, time.perf_counter() - t1


@dataclasses.dataclass
class Repeats:
    """K seeds of one tuner: per seed the best cost and gains, the running best per iteration
    (`history` (K, n_iters)) and the evaluations it took to reach `target` (inf: never);
    `median` and `iqr` of the best costs."""

    tuner: str
    params: tuple
    best_costs: np.ndarray
    best_thetas: np.ndarray
    history: np.ndarray
    target: float
    evals_to_target: np.ndarray
    n_evals: int
    wall_s: float
    compile_s: float

    def evals_to(self, target: float) -> np.ndarray:
        """Per seed, the evaluations until the running best first reaches `target` (inf:
        never)."""
        reached = self.history <= target
        per_iteration = self.n_evals // self.history.shape[1]
        return np.where(reached.any(axis=1), (reached.argmax(axis=1) + 1) * per_iteration,
                        np.inf).astype(float)

    @property
    def median(self) -> float:
        return float(np.median(self.best_costs))

    @property
    def iqr(self) -> float:
        q1, q3 = np.percentile(self.best_costs, [25, 75])
        return float(q3 - q1)

    def as_dict(self) -> dict:
        return dict(tuner=self.tuner, params=list(self.params), best_costs=self.best_costs.tolist(),
                    best_thetas=self.best_thetas.tolist(), median=self.median, iqr=self.iqr,
                    target=self.target, evals_to_target=self.evals_to_target.tolist(),
                    n_evals=self.n_evals, wall_s=self.wall_s, compile_s=self.compile_s)


def run_repeats(tuner: AbstractTuner, objective, keys, n_iters: int, target: Optional[float] = None,
                devices: int = 1, start: str = "defaults", share_compiled: bool = False) -> Repeats:
    """K = len(keys) runs of `tuner` on `objective` as one vmapped batch (module doc); `keys`
    a (K,) array of JAX keys (e.g. `jax.random.split(key, K)`). target: the cost whose first
    reach is counted (default: the median of the K best costs). start: "defaults" or "random"
    (each seed from its own random point of the box; `tune.run`'s `start`). share_compiled:
    as `tune.run`'s."""
    from .function_objective import FunctionObjective
    from .objective import Objective

    owner = "tune.run_repeats"
    if not isinstance(tuner, AbstractTuner):
        raise ValueError(f"{owner}: parameter 'tuner' must be a jaxctrl tuner, got {type(tuner).__name__}")
    if not isinstance(objective, (Objective, FunctionObjective)) or getattr(objective, "n_costs", 1) != 1:
        raise ValueError(f"{owner}: parameter 'objective' must be a single-cost tune.objective")
    if not jnp.issubdtype(keys.dtype, jax.dtypes.prng_key) or keys.ndim != 1 or keys.shape[0] < 1:
        raise ValueError(f"{owner}: parameter 'keys' must be a (K,) array of JAX keys "
                         "(jax.random.split(key, K))")
    if not isinstance(n_iters, (int, np.integer)) or n_iters < 1:
        raise ValueError(f"{owner}: parameter 'n_iters' must be an integer >= 1, got {n_iters!r}")
    check_choice(owner, "start", start, STARTS)
    states, zs, values, compile_s, wall_s = vmapped_tuners(objective, tuner, keys, int(n_iters),
                                                           devices=devices, start=start,
                                                           share_compiled=share_compiled)
    best_z, best_j = jax.vmap(tuner.best)(states)
    values = np.asarray(values)  # (n_iters, K, P)
    safe = np.where(np.isnan(values), np.inf, values)
    history = np.minimum.accumulate(safe.min(axis=2), axis=0).T  # (K, n_iters)
    best_costs = np.asarray(best_j, dtype=float)
    target = float(np.median(best_costs)) if target is None else float(target)
    population = values.shape[2]
    thetas = np.asarray(jax.vmap(objective.decode)(best_z))
    out = Repeats(tuner=tuner.name, params=tuple(objective.params), best_costs=best_costs,
                  best_thetas=thetas, history=history, target=target,
                  evals_to_target=np.empty(0), n_evals=int(values.shape[0] * population),
                  wall_s=wall_s, compile_s=compile_s)
    out.evals_to_target = out.evals_to(target)
    return out
