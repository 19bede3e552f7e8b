"""Global-best particle swarm optimisation with a constriction factor (thesis 2.2.4).

    V_i <- chi (w V_i + c1 r1 (P_i - X_i) + c2 r2 (P_g - X_i))        (2.6)
    X_i <- X_i + V_i                                                  (2.7)

r1, r2 ~ U[0, 1] drawn per particle and per dimension; P_i the particle's best, P_g the
swarm's. Defaults are Clerc and Kennedy's constriction (chi = 0.7298, c1 = c2 = 2.05, w = 1;
the thesis gives no constants). Velocities are clamped to `v_max` times the box
width per dimension. Bounds: a particle that leaves the box is put back on the wall it crossed
and that velocity component is zeroed ("absorbing" walls); `boundary="reflect"` mirrors it back
instead and reverses the component. The first particle starts at the current gains, the rest
uniformly in the box, with velocities uniform in +-v_max width.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from .._validation import check_choice, check_positive
from ._base import AbstractTuner, Box, safe, update_best


class PSOState(eqx.Module):
    x: jax.Array
    v: jax.Array
    pbest_x: jax.Array
    pbest_j: jax.Array
    gbest_x: jax.Array
    gbest_j: jax.Array


class PSO(AbstractTuner):
    """Global-best PSO; one iteration = one evaluation of the whole swarm."""

    n_particles: int = eqx.field(static=True, default=30)
    chi: float = 0.7298
    w: float = 1.0
    c1: float = 2.05
    c2: float = 2.05
    v_max: float = 0.2
    boundary: str = eqx.field(static=True, default="absorb")
    name = "pso"

    def __check_init__(self):
        if not isinstance(self.n_particles, int) or self.n_particles < 1:
            raise ValueError(f"PSO: parameter 'n_particles' must be an integer >= 1, got {self.n_particles!r}")
        for label in ("chi", "w", "c1", "c2", "v_max"):
            check_positive("PSO", label, getattr(self, label))
        check_choice("PSO", "boundary", self.boundary, ("absorb", "reflect"))

    def population_size(self, dim: int) -> int:
        return self.n_particles

    def init(self, key, box: Box) -> PSOState:
        kx, kv = jax.random.split(key)
        d = box.lo.shape[0]
        x = box.uniform(kx, self.n_particles)
        vmax = self.v_max * box.width[None]
        v = (2 * jax.random.uniform(kv, (self.n_particles, d), dtype=x.dtype) - 1) * vmax
        inf = jnp.full((self.n_particles,), jnp.inf, dtype=x.dtype)
        return PSOState(x=x, v=v, pbest_x=x, pbest_j=inf, gbest_x=box.z0, gbest_j=jnp.array(jnp.inf, x.dtype))

    def ask(self, key, state: PSOState, box: Box):
        return state.x, state

    def tell(self, key, state: PSOState, box: Box, z, costs, grads=None) -> PSOState:
        costs = safe(costs)
        improved = costs < state.pbest_j
        pbest_x = jnp.where(improved[:, None], z, state.pbest_x)
        pbest_j = jnp.where(improved, costs, state.pbest_j)
        gbest_x, gbest_j = update_best(state.gbest_x, state.gbest_j, z, costs)
        r1, r2 = jax.random.uniform(key, (2,) + z.shape, dtype=z.dtype)
        v = self.chi * (self.w * state.v + self.c1 * r1 * (pbest_x - z)
                        + self.c2 * r2 * (gbest_x[None] - z))
        vmax = jnp.broadcast_to(self.v_max * box.width, v.shape)
        v = jnp.clip(v, -vmax, vmax)
        x = z + v
        if self.boundary == "absorb":
            lo, hi = box.lo[None], box.hi[None]
            outside = (x < lo) | (x > hi)
            x, v = box.clip(x), jnp.where(outside, 0.0, v)
        else:
            lo, hi = box.lo[None], box.hi[None]
            x = jnp.where(x < lo, 2 * lo - x, x)
            x = jnp.where(x > hi, 2 * hi - x, x)
            v = jnp.where((z + v < lo) | (z + v > hi), -v, v)
            x = box.clip(x)
        return PSOState(x=x, v=v, pbest_x=pbest_x, pbest_j=pbest_j, gbest_x=gbest_x, gbest_j=gbest_j)

    def best(self, state: PSOState):
        return state.gbest_x, state.gbest_j
