"""Any evosax (>= 0.2) strategy under jaxctrl's ask/tell, e.g. CMA-ES.

    >>> from evosax.algorithms import CMA_ES
    >>> tuner = Evosax(CMA_ES, population_size=16)                   # doctest: +SKIP

The strategy searches jaxctrl's search coordinates (log gains) from the current gains; its
proposals are clipped into the box before evaluation and the strategy is told the costs of
the clipped points. A diverged evaluation (+inf) is told as a large finite cost (1e30) so that
the strategy's fitness shaping stays finite. Distribution-based strategies start with
`std_init` = `init_std` times the mean box width (where the strategy has that parameter);
`params` (a dict of strategy parameters) overrides the strategy's defaults.
evosax is optional: `pip install evosax`.
"""

from __future__ import annotations

from typing import Any, Optional

import equinox as eqx
import jax
import jax.numpy as jnp

from ._base import AbstractTuner, Box, safe, update_best

_BIG = 1e30


def _evosax_broadcasting():
    """evosax relies on implicit rank promotion; allow it inside its calls only."""
    return jax.numpy_rank_promotion("allow")


class EvosaxState(eqx.Module):
    inner: Any
    best_z: jax.Array
    best_j: jax.Array


class Evosax(AbstractTuner):
    """Adapter: `strategy` is an evosax algorithm class (or a name in evosax.algorithms)."""

    strategy: Any = eqx.field(static=True)
    population_size_: int = eqx.field(static=True, default=16)
    init_std: float = eqx.field(static=True, default=0.3)
    params: Optional[tuple] = eqx.field(static=True, default=None)
    name = "evosax"

    def __init__(self, strategy, population_size: int = 16, init_std: float = 0.3,
                 params: Optional[dict] = None):
        try:
            import evosax.algorithms as algorithms
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise ValueError("Evosax: the optional package 'evosax' is not installed "
                             "(pip install evosax)") from err
        if isinstance(strategy, str):
            if not hasattr(algorithms, strategy):
                raise ValueError(f"Evosax: unknown strategy {strategy!r}; valid strategies are "
                                 f"{[n for n in dir(algorithms) if n[:1].isupper()]}")
            strategy = getattr(algorithms, strategy)
        if not isinstance(population_size, int) or population_size < 2:
            raise ValueError(f"Evosax: parameter 'population_size' must be an integer >= 2, got {population_size!r}")
        self.strategy = strategy
        self.population_size_ = population_size
        self.init_std = float(init_std)
        self.params = None if params is None else tuple(sorted(params.items()))

    def population_size(self, dim: int) -> int:
        return self.population_size_

    def _algorithm(self, dim, dtype):
        return self.strategy(population_size=self.population_size_, solution=jnp.zeros(dim, dtype))

    def _params(self, algorithm, box: Box):
        params = algorithm.default_params
        if hasattr(params, "std_init"):
            params = params.replace(std_init=jnp.asarray(self.init_std * jnp.mean(box.width)))
        if self.params:
            params = params.replace(**dict(self.params))
        return params

    def init(self, key, box: Box) -> EvosaxState:
        d = box.lo.shape[0]
        algorithm = self._algorithm(d, box.lo.dtype)
        params = self._params(algorithm, box)
        from evosax.algorithms.distribution_based.base import DistributionBasedAlgorithm

        with _evosax_broadcasting():
            if isinstance(algorithm, DistributionBasedAlgorithm):
                inner = algorithm.init(key, box.z0, params)
            else:
                population = box.uniform(key, self.population_size_)
                inner = algorithm.init(key, population, jnp.full(self.population_size_, _BIG), params)
        return EvosaxState(inner=inner, best_z=box.z0, best_j=jnp.array(jnp.inf, box.lo.dtype))

    def ask(self, key, state: EvosaxState, box: Box):
        algorithm = self._algorithm(box.lo.shape[0], box.lo.dtype)
        with _evosax_broadcasting():
            z, inner = algorithm.ask(key, state.inner, self._params(algorithm, box))
        return box.clip(z), EvosaxState(inner=inner, best_z=state.best_z, best_j=state.best_j)

    def tell(self, key, state: EvosaxState, box: Box, z, costs, grads=None) -> EvosaxState:
        costs = safe(costs)
        best_z, best_j = update_best(state.best_z, state.best_j, z, costs)
        algorithm = self._algorithm(box.lo.shape[0], box.lo.dtype)
        fitness = jnp.minimum(costs, _BIG)
        with _evosax_broadcasting():
            inner, _ = algorithm.tell(key, z, fitness, state.inner, self._params(algorithm, box))
        return EvosaxState(inner=inner, best_z=best_z, best_j=best_j)

    def best(self, state: EvosaxState):
        return state.best_z, state.best_j
