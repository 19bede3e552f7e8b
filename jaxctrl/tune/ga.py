"""Genetic algorithm (thesis 2.2.3): selection, crossover, mutation, elitism.

One generation (one iteration) evaluates the whole population, then:
1. selection of parents, `"roulette"` (probability proportional to the fitness 1 / (1 + J),
   J >= 0 for the integral criteria; a diverged member, J = inf, has fitness 0) or
   `"tournament"` (the best of `tournament_size` members drawn at random);
2. crossover with probability `crossover_rate` per pair;
3. mutation with a low probability per gene (`mutation_rate`, default 1/genes);
4. elitism: the `n_elite` best members pass unchanged.

`encoding="real"` (default): genes are the search coordinates; blend crossover BLX-alpha
(children uniform on the parents' interval widened by alpha on each side) and Gaussian mutation
with standard deviation `mutation_scale` times the box width, clipped to the box.
`encoding="binary"` (the thesis's chromosomes of binary strings): each coordinate is
`n_bits` bits mapped linearly onto [lo, hi]; single-point crossover over the whole chromosome
and bit-flip mutation. The first member starts at the current gains (quantised in binary).
"""

from __future__ import annotations

from typing import Optional

import equinox as eqx
import jax
import jax.numpy as jnp

from .._validation import check_choice, check_positive
from ._base import AbstractTuner, Box, safe, update_best


class GAState(eqx.Module):
    genes: jax.Array  # (P, d) real or (P, d * n_bits) bits as 0/1
    best_z: jax.Array
    best_j: jax.Array


class GA(AbstractTuner):
    """Real- or binary-coded GA with roulette or tournament selection and elitism."""

    population: int = eqx.field(static=True, default=30)
    encoding: str = eqx.field(static=True, default="real")
    selection: str = eqx.field(static=True, default="roulette")
    tournament_size: int = eqx.field(static=True, default=2)
    crossover_rate: float = 0.8
    mutation_rate: Optional[float] = None
    mutation_scale: float = 0.1
    blend_alpha: float = 0.3
    n_bits: int = eqx.field(static=True, default=16)
    n_elite: int = eqx.field(static=True, default=2)
    name = "ga"

    def __check_init__(self):
        if not isinstance(self.population, int) or self.population < 2:
            raise ValueError(f"GA: parameter 'population' must be an integer >= 2, got {self.population!r}")
        check_choice("GA", "encoding", self.encoding, ("real", "binary"))
        check_choice("GA", "selection", self.selection, ("roulette", "tournament"))
        if not 0 <= self.n_elite < self.population:
            raise ValueError(f"GA: parameter 'n_elite' must be in [0, population), got {self.n_elite}")
        if not 1 <= self.n_bits <= 30:
            raise ValueError(f"GA: parameter 'n_bits' must be in 1..30, got {self.n_bits}")
        check_positive("GA", "mutation_scale", self.mutation_scale)

    def population_size(self, dim: int) -> int:
        return self.population

    # genotype <-> search coordinates
    def _decode(self, genes, box: Box):
        if self.encoding == "real":
            return genes
        p, d = genes.shape[0], box.lo.shape[0]
        bits = genes.reshape(p, d, self.n_bits)
        weights = 2.0 ** jnp.arange(self.n_bits - 1, -1, -1, dtype=box.lo.dtype)
        frac = (bits * weights[None, None]).sum(-1) / (2.0**self.n_bits - 1)
        return box.lo[None] + frac * box.width[None]

    def _encode_binary(self, z, box: Box):
        frac = jnp.clip((z - box.lo[None]) / box.width[None], 0.0, 1.0)
        ints = jnp.round(frac * (2**self.n_bits - 1)).astype(jnp.int32)
        shifts = jnp.arange(self.n_bits - 1, -1, -1, dtype=jnp.int32)
        bits = (ints[..., None] >> shifts.reshape((1,) * ints.ndim + (-1,))) & 1
        return bits.reshape(z.shape[:-1] + (-1,)).astype(box.lo.dtype)

    def init(self, key, box: Box) -> GAState:
        z = box.uniform(key, self.population)
        genes = z if self.encoding == "real" else self._encode_binary(z, box)
        return GAState(genes=genes, best_z=box.z0, best_j=jnp.array(jnp.inf, box.lo.dtype))

    def ask(self, key, state: GAState, box: Box):
        return self._decode(state.genes, box), state

    def _select(self, key, costs, n):
        p = self.population
        if self.selection == "roulette":
            fitness = jnp.where(jnp.isfinite(costs), 1.0 / (1.0 + jnp.maximum(costs, 0.0)), 0.0)
            total = fitness.sum()
            probs = jnp.where(total > 0, fitness / jnp.where(total > 0, total, 1.0), 1.0 / p)
            return jax.random.choice(key, p, (n,), p=probs)
        entrants = jax.random.randint(key, (n, self.tournament_size), 0, p)
        winner = jnp.argmin(costs[entrants], axis=1)
        return jnp.take_along_axis(entrants, winner[:, None], axis=1)[:, 0]

    def tell(self, key, state: GAState, box: Box, z, costs, grads=None) -> GAState:
        costs = safe(costs)
        best_z, best_j = update_best(state.best_z, state.best_j, z, costs)
        k_sel, k_cross, k_mut, k_where = jax.random.split(key, 4)
        p, genes = self.population, state.genes
        n_pairs = (p + 1) // 2
        parents = genes[self._select(k_sel, costs, 2 * n_pairs)].reshape(n_pairs, 2, -1)
        a, b = parents[:, 0], parents[:, 1]
        do_cross = jax.random.uniform(k_where, (n_pairs, 1)) < self.crossover_rate
        length = genes.shape[1]
        rate = self.mutation_rate if self.mutation_rate is not None else 1.0 / length
        if self.encoding == "real":
            u = jax.random.uniform(k_cross, (2,) + a.shape, dtype=a.dtype)
            lo_, hi_ = jnp.minimum(a, b), jnp.maximum(a, b)
            span = hi_ - lo_
            kids = (lo_ - self.blend_alpha * span)[None] + u * ((1 + 2 * self.blend_alpha) * span)[None]
            c1, c2 = jnp.where(do_cross, kids[0], a), jnp.where(do_cross, kids[1], b)
            children = jnp.concatenate([c1, c2])[:p]
            k_m1, k_m2 = jax.random.split(k_mut)
            mutate = jax.random.uniform(k_m1, children.shape) < rate
            noise = jax.random.normal(k_m2, children.shape, dtype=children.dtype)
            children = box.clip(children + mutate * noise * self.mutation_scale * box.width[None])
        else:
            point = jax.random.randint(k_cross, (n_pairs, 1), 1, length)
            head = jnp.arange(length)[None] < point
            c1 = jnp.where(do_cross & ~head, b, a)
            c2 = jnp.where(do_cross & ~head, a, b)
            children = jnp.concatenate([c1, c2])[:p]
            flip = jax.random.uniform(k_mut, children.shape) < rate
            children = jnp.where(flip, 1.0 - children, children)
        if self.n_elite:
            elite = jnp.argsort(costs)[: self.n_elite]
            children = children.at[: self.n_elite].set(genes[elite])
        return GAState(genes=children, best_z=best_z, best_j=best_j)

    def best(self, state: GAState):
        return state.best_z, state.best_j
