"""Nelder-Mead simplex search as MATLAB's fminsearch runs it (Lagarias et al. 1998).

Coefficients: reflection rho = 1, expansion chi = 2, contraction psi = 1/2, shrink sigma = 1/2.
Each iteration evaluates exactly one point per simplex, so an evaluation budget means what it
means for fminsearch: the initial simplex (d + 1 points: the start and the start moved by 5 %
of each coordinate, 0.00025 where it is 0, fminsearch's rule, here in search coordinates), then
reflect; expand or contract outside/inside when the reflection says so; shrink towards the best
vertex (d more points) when a contraction fails. The method is a state machine whose phase is
part of the state, so it runs in the same compiled loop as the population methods.

`n_starts` simplexes run side by side in one vmapped evaluation (multi-start): the first from
the current gains, the others from points uniform in the box. fminsearch has no bounds: here
every trial point is clipped to the box (documented departure).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from ._base import AbstractTuner, Box, safe, update_best

INIT, REFLECT, EXPAND, OUTSIDE, INSIDE, SHRINK = range(6)
RHO, CHI, PSI, SIGMA = 1.0, 2.0, 0.5, 0.5


class SimplexState(eqx.Module):
    simplex: jax.Array  # (S, d + 1, d), sorted by cost outside the INIT and SHRINK phases
    costs: jax.Array  # (S, d + 1)
    phase: jax.Array  # (S,)
    index: jax.Array  # (S,) vertex being evaluated in INIT / SHRINK
    x_reflect: jax.Array  # (S, d)
    j_reflect: jax.Array  # (S,)
    best_z: jax.Array
    best_j: jax.Array


def _sorted(simplex, costs):
    order = jnp.argsort(costs)
    return simplex[order], costs[order]


def _trial_point(simplex, phase, index):
    centroid = jnp.mean(simplex[:-1], axis=0)
    worst = simplex[-1]
    candidates = jnp.stack([
        simplex[index],
        centroid + RHO * (centroid - worst),
        centroid + RHO * CHI * (centroid - worst),
        centroid + PSI * RHO * (centroid - worst),
        centroid - PSI * (centroid - worst),
        simplex[0] + SIGMA * (simplex[index] - simplex[0]),
    ])
    return candidates[phase]


def _learn(simplex, costs, phase, index, xr, jr, x, j):
    """One simplex's transition after evaluating x (cost j) in `phase`."""
    n_vertices = simplex.shape[0]

    def accept(point, value):
        s, c = _sorted(simplex.at[-1].set(point), costs.at[-1].set(value))
        return s, c, REFLECT, 0, xr, jr

    def on_init():
        c = costs.at[index].set(j)
        done = index + 1 == n_vertices
        s2, c2 = _sorted(simplex, c)
        return (jnp.where(done, s2, simplex), jnp.where(done, c2, c),
                jnp.where(done, REFLECT, INIT), jnp.where(done, 0, index + 1), xr, jr)

    def on_reflect():
        accepted = accept(x, j)
        nxt = jnp.where(j < costs[0], EXPAND, jnp.where(j < costs[-1], OUTSIDE, INSIDE))
        take = (costs[0] <= j) & (j < costs[-2])
        return tuple(jnp.where(take, a, b) for a, b in
                     zip(accepted, (simplex, costs, nxt, 0, x, j)))

    def on_expand():
        better = j < jr
        return accept(jnp.where(better, x, xr), jnp.where(better, j, jr))

    def contraction(ok):
        accepted = accept(x, j)
        return tuple(jnp.where(ok, a, b) for a, b in
                     zip(accepted, (simplex, costs, SHRINK, 1, xr, jr)))

    def on_shrink():
        s, c = simplex.at[index].set(x), costs.at[index].set(j)
        done = index + 1 == n_vertices
        s2, c2 = _sorted(s, c)
        return (jnp.where(done, s2, s), jnp.where(done, c2, c),
                jnp.where(done, REFLECT, SHRINK), jnp.where(done, 0, index + 1), xr, jr)

    def typed(branch):  # lax.switch needs identical output types from every branch
        def run():
            s, c, ph, ix, x_r, j_r = branch()
            return (jnp.asarray(s, simplex.dtype), jnp.asarray(c, costs.dtype),
                    jnp.asarray(ph, jnp.int32), jnp.asarray(ix, jnp.int32),
                    jnp.asarray(x_r, xr.dtype), jnp.asarray(j_r, jr.dtype))
        return run

    branches = [on_init, on_reflect, on_expand, lambda: contraction(j <= jr),
                lambda: contraction(j < costs[-1]), on_shrink]
    return lax.switch(phase, [typed(b) for b in branches])


class NelderMead(AbstractTuner):
    """fminsearch's Nelder-Mead; `n_starts` simplexes at once, one point each per iteration."""

    n_starts: int = eqx.field(static=True, default=1)
    name = "nelder_mead"

    def __check_init__(self):
        if not isinstance(self.n_starts, int) or self.n_starts < 1:
            raise ValueError(f"NelderMead: parameter 'n_starts' must be an integer >= 1, got {self.n_starts!r}")

    def population_size(self, dim: int) -> int:
        return self.n_starts

    def init(self, key, box: Box) -> SimplexState:
        starts = box.uniform(key, self.n_starts)
        d = box.lo.shape[0]
        step = jnp.where(starts == 0, 0.00025, 0.05 * jnp.abs(starts))
        step = jnp.where(starts + step > box.hi[None], -step, step)  # stay inside the box
        simplex = jnp.concatenate([starts[:, None], starts[:, None] + step[:, None] * jnp.eye(d)[None]], 1)
        s = self.n_starts
        dtype = box.lo.dtype
        return SimplexState(
            simplex=box.clip(simplex), costs=jnp.full((s, d + 1), jnp.inf, dtype),
            phase=jnp.full((s,), INIT, jnp.int32), index=jnp.zeros((s,), jnp.int32),
            x_reflect=starts, j_reflect=jnp.full((s,), jnp.inf, dtype),
            best_z=box.z0, best_j=jnp.array(jnp.inf, dtype))

    def ask(self, key, state: SimplexState, box: Box):
        z = jax.vmap(_trial_point)(state.simplex, state.phase, state.index)
        return box.clip(z), state

    def tell(self, key, state: SimplexState, box: Box, z, costs, grads=None) -> SimplexState:
        costs = safe(costs)
        best_z, best_j = update_best(state.best_z, state.best_j, z, costs)
        simplex, vertex_costs, phase, index, xr, jr = jax.vmap(_learn)(
            state.simplex, state.costs, state.phase, state.index, state.x_reflect,
            state.j_reflect, z, costs)
        return SimplexState(simplex=simplex, costs=vertex_costs, phase=phase.astype(jnp.int32),
                            index=index.astype(jnp.int32), x_reflect=xr, j_reflect=jr,
                            best_z=best_z, best_j=best_j)

    def best(self, state: SimplexState):
        return state.best_z, state.best_j
