"""The trade-off front of two or more costs (tracking against chattering: ISTE against TV).

`pareto(objective, ...)` takes an objective with several costs
(`tune.objective(..., cost=("iste", "tv"))`, whose value is the vector of costs) and runs a
scalarisation sweep: W copies of a population tuner, copy i minimising

    s_i(theta) = sum_k w_ik log J_k(theta),      w_i on the simplex (i = 1 .. W)

(log costs: the costs differ by decades, and the weighted sum of logs, a weighted product,
reaches the non-convex parts of a front a weighted sum of costs cannot). Every iteration asks
all W populations, evaluates the W x P points in one vmapped call of the vector objective,
and tells each population its own scalarised costs (the tuners vmapped over the weights). The
front is the non-dominated set of every point evaluated: no other point is at least as good in
every cost and better in one. Infeasible and diverged points never enter it. The loop is
`tune.parallel.vmapped_tuners`, which `run_repeats` shares.
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from ._base import AbstractTuner
from .constraints import INFEASIBLE
from .objective import Objective
from .parallel import vmapped_tuners


@dataclasses.dataclass
class Front:
    """The non-dominated points: `costs` (K, m) in the order of `cost_names`, `thetas` (K, d)
    natural gains in the order of `params`, sorted by the first cost; `n_evals` points were
    evaluated (`n_infeasible` broke a constraint, `n_diverged` diverged); `wall_s` and
    `compile_s` as in `TuneResult`."""

    cost_names: tuple
    params: tuple
    costs: np.ndarray
    thetas: np.ndarray
    weights: np.ndarray
    n_evals: int
    n_diverged: int
    n_infeasible: int
    wall_s: float
    compile_s: float

    def records(self) -> list[dict]:
        """One row per point: a column per cost and per gain (element)."""
        names = list(self.params)
        if len(names) != self.thetas.shape[1]:
            names = [f"theta{j}" for j in range(self.thetas.shape[1])]
        return [{**dict(zip(self.cost_names, map(float, c))), **dict(zip(names, map(float, t)))}
                for c, t in zip(self.costs, self.thetas)]

    def as_dict(self) -> dict:
        return dict(cost_names=list(self.cost_names), params=list(self.params),
                    points=self.records(), weights=self.weights.tolist(), n_evals=self.n_evals,
                    n_diverged=self.n_diverged, n_infeasible=self.n_infeasible,
                    wall_s=self.wall_s, compile_s=self.compile_s)


def non_dominated(costs) -> np.ndarray:
    """Indices of the non-dominated rows of costs (N, m) (minimisation; of equal rows the
    first), finite rows only."""
    costs = np.asarray(costs, dtype=float)
    keep = np.nonzero(np.all(np.isfinite(costs), axis=1))[0]
    c = costs[keep]
    # row i is dominated if some row is <= in every cost and < in one
    leq = np.all(c[:, None, :] <= c[None, :, :], axis=2)  # leq[j, i]: j <= i everywhere
    lt = np.any(c[:, None, :] < c[None, :, :], axis=2)
    dominated = np.any(leq & lt, axis=0)
    equal = leq & leq.T
    first_equal = np.argmax(equal, axis=0)  # the first row equal to each row
    chosen = ~dominated & (first_equal == np.arange(c.shape[0]))
    return keep[chosen]


def default_weights(n_weights: int, n_costs: int, key=None) -> np.ndarray:
    """W weight vectors on the simplex: evenly spaced for two costs, else the corners and
    Dirichlet(1) draws."""
    if n_costs == 2:
        w = np.linspace(0.0, 1.0, n_weights)
        return np.stack([w, 1.0 - w], axis=1)
    corners = np.eye(n_costs)[: min(n_costs, n_weights)]
    rest = np.asarray(jax.random.dirichlet(jax.random.key(0) if key is None else key,
                                           jnp.ones(n_costs), (n_weights - corners.shape[0],)))
    return np.concatenate([corners, rest])


def _scalarised(costs, w):
    """s = sum_k w_k log J_k (rows of costs (P, m)); +inf where a cost is not finite or the
    point broke a constraint."""
    bad = jnp.any(~jnp.isfinite(costs) | (costs >= INFEASIBLE), axis=-1)
    logs = jnp.log(jnp.maximum(costs, jnp.finfo(costs.dtype).tiny))
    value = jnp.sum(w * jnp.where(bad[..., None], 0.0, logs), axis=-1)
    return jnp.where(bad, jnp.inf, value)


def pareto(objective: Objective, tuner: Optional[AbstractTuner] = None, key=None,
           n_iters: int = 15, n_weights: int = 16, devices: Optional[int] = 1,
           weights=None) -> Front:
    """The front of `objective`'s costs by a scalarisation sweep (module doc): `n_weights`
    populations of `tuner` (default `PSO(n_particles=16)`), `n_iters` iterations, every
    weight's population in one evaluation per iteration. `weights` (W, m), rows of
    non-negative numbers summing to 1, replaces `default_weights(n_weights, m)` and may have
    one row (one weighted tuning)."""
    from .pso import PSO

    owner = "tune.pareto"
    if not isinstance(objective, Objective) or objective.n_costs < 2:
        raise ValueError(f"{owner}: parameter 'objective' must have two or more costs "
                         "(tune.objective(..., cost=('iste', 'tv'))), got "
                         f"{getattr(objective, 'cost', type(objective).__name__)!r}")
    tuner = PSO(n_particles=16) if tuner is None else tuner
    if not isinstance(tuner, AbstractTuner) or tuner.needs_grad:
        raise ValueError(f"{owner}: parameter 'tuner' must be a population tuner (PSO, GA, "
                         f"NelderMead), got {type(tuner).__name__}")
    checks = (("n_iters", n_iters, 1),) + ((("n_weights", n_weights, 2),) if weights is None else ())
    for name, value, low in checks:
        if not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{owner}: parameter '{name}' must be an integer >= {low}, got {value!r}")
    if weights is None:
        weights = default_weights(n_weights, objective.n_costs)
    weights = np.asarray(weights, dtype=float)
    if (weights.ndim != 2 or weights.shape[1] != objective.n_costs or weights.shape[0] < 1
            or np.any(weights < 0) or np.any(np.abs(weights.sum(axis=1) - 1.0) > 1e-9)):
        raise ValueError(f"{owner}: parameter 'weights' must be (W, {objective.n_costs}) rows of "
                         f"non-negative numbers summing to 1, got {weights.tolist()!r}")
    n_weights = weights.shape[0]
    key = jax.random.key(0) if key is None else key
    w = jnp.asarray(weights, dtype=objective.lo.dtype)
    _, zs, costs, compile_s, wall = vmapped_tuners(
        objective, tuner, jax.random.split(key, n_weights), int(n_iters),
        scalarise=lambda values, w_k: _scalarised(values, w_k[None, :]), extra=w,
        devices=1 if devices is None else int(devices))
    zs = np.asarray(zs).reshape(-1, objective.dim)
    costs = np.asarray(costs).reshape(-1, objective.n_costs)
    finite = np.all(np.isfinite(costs), axis=1)
    infeasible = finite & np.any(costs >= INFEASIBLE, axis=1)
    candidates = np.where(infeasible[:, None], np.inf, costs)
    chosen = non_dominated(candidates)
    chosen = chosen[np.argsort(costs[chosen, 0], kind="stable")]
    thetas = np.asarray(objective.decode(jnp.asarray(zs[chosen])))
    return Front(cost_names=objective.cost_names, params=objective.params, costs=costs[chosen],
                 thetas=thetas, weights=np.asarray(w), n_evals=int(costs.shape[0]),
                 n_diverged=int(np.sum(~finite)), n_infeasible=int(np.sum(infeasible)),
                 wall_s=wall, compile_s=compile_s)
