"""The ask/tell interface every tuner implements, and the search box it works in.

A tuner is an equinox Module of hyperparameters; its state is an explicit pytree. One
iteration of `jaxctrl.tune.run` is

    Z, state = tuner.ask(key, state, box)          # (population, d) search points
    J        = objective.search_cost(Z)            # one vmapped (and sharded) call
    state    = tuner.tell(key, state, box, Z, J, grads)

and `tuner.best(state)` is the best (z, J) seen so far. Tuners minimise; +inf marks a
diverged evaluation and must never become NaN in a tuner's arithmetic.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Array


class Box(eqx.Module):
    """The search box [lo, hi] (search coordinates) and the starting point z0."""

    lo: Array
    hi: Array
    z0: Array

    @property
    def width(self):
        return self.hi - self.lo

    def clip(self, z):
        return jnp.clip(z, jnp.broadcast_to(self.lo, z.shape), jnp.broadcast_to(self.hi, z.shape))

    def uniform(self, key, n):
        """n points uniform in the box; the first is z0 (the current gains are a candidate)."""
        u = jax.random.uniform(key, (n, self.lo.shape[0]), dtype=self.lo.dtype)
        return (self.lo[None] + u * self.width[None]).at[0].set(self.z0)

    def started(self, start: str, key) -> "Box":
        """This box with z0 = the objective's start (`start="defaults"`) or a point drawn
        uniformly from the box by `key` (`start="random"`: a comparison of tuners that none
        starts from the tuned defaults)."""
        if start == "defaults":
            return self
        u = jax.random.uniform(jax.random.fold_in(key, START_STREAM), self.lo.shape, self.lo.dtype)
        return Box(lo=self.lo, hi=self.hi, z0=self.lo + u * self.width)


START_STREAM = 0x5A17  # the key stream of a random start, apart from the tuner's own
STARTS = ("defaults", "random")


class AbstractTuner(eqx.Module):
    """Minimiser with an explicit state: `init`, `ask`, `tell`, `best`, `population_size`."""

    needs_grad: ClassVar[bool] = False
    name: ClassVar[str] = "tuner"

    @abc.abstractmethod
    def population_size(self, dim: int) -> int:
        """Evaluations per iteration."""

    @abc.abstractmethod
    def init(self, key, box: Box):
        """The initial state."""

    @abc.abstractmethod
    def ask(self, key, state, box: Box):
        """(Z (population, d), state): the points to evaluate next."""

    @abc.abstractmethod
    def tell(self, key, state, box: Box, z, costs, grads=None):
        """The state after learning the costs (and, for gradient tuners, grads) of z."""

    @abc.abstractmethod
    def best(self, state):
        """(z_best (d,), J_best) seen so far."""


def safe(costs):
    """Costs with NaN mapped to +inf (a NaN must never win a comparison)."""
    return jnp.where(jnp.isnan(costs), jnp.inf, costs)


def update_best(best_z, best_j, z, costs):
    """The running best after a batch (z (P, d), costs (P,))."""
    costs = safe(costs)
    i = jnp.argmin(costs)
    better = costs[i] < best_j
    return jnp.where(better, z[i], best_z), jnp.where(better, costs[i], best_j)
