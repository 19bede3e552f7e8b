"""Constraints on the closed loop of a tuning: limits a control engineer puts on a real arm.

A constraint maps a `Trajectory` to a margin g (>= 0: it holds) and a value (what is limited,
in its units):

    max_torque(L)         value max_t |tau_i(t)|                       g = min_i (1 - value_i / L_i)
    max_torque_rate(R)    value TV(tau_i) / (t1 - t0)  (N m / s)         g = min_i (1 - value_i / R)
    max_error(E, after)   value max_{t >= after} |q_d,i - q_i|           g = min_i (1 - value_i / E)
    margin(fn, name)      any fn(traj) -> g, value g

(tau is the control torque at the objective's samples, before the disturbance.)

The feasibility rule, the same for every tuner (`Objective` applies it to the cost):

    J_c(theta) = J(theta)                      if every g_k >= 0
               = INFEASIBLE + sum_k max(0, -g_k)  otherwise

so every infeasible point ranks behind every feasible one (J < INFEASIBLE), infeasible points
rank by their violation (a gradient tuner follows it back into the feasible set), and the
cost stays finite: a violation is counted apart from a divergence (+inf) in `TuneResult`.
"""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array

INFEASIBLE = 1e12  # the cost floor of a point that breaks a constraint (module doc)


class Constraint(eqx.Module):
    """One limit on the closed loop: `margin(traj)` >= 0 where it holds, `value(traj)` the
    limited quantity (per joint where it has one), `limit` its bound (NaN for `margin`)."""

    name: str = eqx.field(static=True)
    kind: str = eqx.field(static=True)  # "max_torque", "max_torque_rate", "max_error", "margin"
    limit: Array
    after: float = eqx.field(static=True, default=0.0)
    fn: Callable | None = eqx.field(static=True, default=None)

    def value(self, traj) -> Array:
        if self.kind == "max_torque":
            return jnp.max(jnp.abs(traj.tau), axis=0)
        if self.kind == "max_torque_rate":
            return jnp.sum(jnp.abs(jnp.diff(traj.tau, axis=0)), axis=0) / (traj.ts[-1] - traj.ts[0])
        if self.kind == "max_error":
            late = (traj.ts >= self.after)[:, None]
            return jnp.max(jnp.where(late, jnp.abs(traj.error), 0.0), axis=0)
        return jnp.asarray(self.fn(traj))

    def margin(self, traj) -> Array:
        if self.kind == "margin":
            return jnp.min(self.value(traj))
        return jnp.min(1.0 - self.value(traj) / self.limit)


def max_torque(limit) -> Constraint:
    """Peak |tau_i| <= limit (N m, shared or per joint)."""
    return Constraint("max_torque", "max_torque", _positive("max_torque", limit))


def max_torque_rate(rate) -> Constraint:
    """The torque's total variation per second TV(tau_i) / T <= rate (N m / s, shared or per
    joint): chattering, measured as the thesis measures it (TV, §2.6)."""
    return Constraint("max_torque_rate", "max_torque_rate", _positive("max_torque_rate", rate))


def max_error(limit, after: float = 0.0) -> Constraint:
    """|q_d,i - q_i| <= limit (rad or m) for t >= after (s): a settling requirement."""
    if not np.isfinite(after) or after < 0:
        raise ValueError(f"tune.constraints.max_error: parameter 'after' must be a time >= 0 s, got {after!r}")
    return Constraint("max_error", "max_error", _positive("max_error", limit), after=float(after))


def margin(fn: Callable, name: str = "margin") -> Constraint:
    """Any constraint: fn(traj) returns a margin, >= 0 where it holds (JAX-traceable)."""
    if not callable(fn):
        raise ValueError(f"tune.constraints.margin: parameter 'fn' must be a function of the "
                         f"Trajectory, got {type(fn).__name__}")
    return Constraint(name, "margin", jnp.asarray(np.nan), fn=fn)


def _positive(name, limit):
    arr = np.atleast_1d(np.asarray(limit, dtype=float))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"tune.constraints.{name}: the limit must be a positive number or one "
                         f"per joint, got {limit!r}")
    return jnp.asarray(arr)


def parse(owner: str, constraints, n_dof: int) -> tuple[Constraint, ...]:
    """`constraints` (None, a Constraint, a sequence of them, or {"max_torque": L,
    "max_torque_rate": R, "max_error": E or (E, after)}) as a tuple of Constraints."""
    if constraints is None:
        return ()
    if isinstance(constraints, Constraint):
        constraints = [constraints]
    if isinstance(constraints, dict):
        makers = {"max_torque": max_torque, "max_torque_rate": max_torque_rate,
                  "max_error": lambda v: max_error(*v) if isinstance(v, tuple) else max_error(v)}
        unknown = sorted(set(constraints) - set(makers))
        if unknown:
            raise ValueError(f"{owner}: unknown constraint(s) {unknown}; valid keys are "
                             f"{sorted(makers)} (or pass tune.constraints.margin(fn))")
        constraints = [makers[k](v) for k, v in constraints.items()]
    out = tuple(constraints)
    for c in out:
        if not isinstance(c, Constraint):
            raise ValueError(f"{owner}: parameter 'constraints' must hold tune.constraints "
                             f"objects, got {type(c).__name__}")
        if c.kind != "margin" and c.limit.shape[0] not in (1, n_dof):
            raise ValueError(f"{owner}: constraint {c.name!r} has {c.limit.shape[0]} limits; the "
                             f"arm has {n_dof} joints (give one, or one per joint)")
    return out


def check_achievable(owner: str, constraints, scenarios) -> None:
    """Refuse, before any compilation, a torque limit that no gains can meet: below the step
    disturbance the controller must cancel (scenarios stacked along a leading axis)."""
    from ..disturbances import StepDisturbance

    step = scenarios.disturbance
    if not isinstance(step, StepDisturbance):
        return
    worst = np.max(np.abs(np.asarray(step.magnitude)).reshape(-1, np.shape(step.magnitude)[-1]), axis=0)
    for c in constraints:
        if c.kind != "max_torque":
            continue
        limit = np.broadcast_to(np.asarray(c.limit), worst.shape)
        low = np.nonzero(limit < worst)[0]
        if low.size:
            i = int(low[0])
            raise ValueError(f"{owner}: the torque limit {limit[i]:g} N m on joint {i} is below "
                             f"the {worst[i]:g} N m step disturbance of scenario "
                             f"{scenarios.name!r}: no gains can hold it (raise the limit or lower "
                             "the disturbance)")


def report(constraints, traj) -> dict:
    """{name: {"value", "limit", "margin", "holds"}} of a concrete trajectory."""
    out = {}
    for c in constraints:
        g = float(c.margin(traj))
        value = np.asarray(c.value(traj), dtype=float)
        out[c.name] = dict(value=value.tolist(), limit=np.asarray(c.limit).tolist(),
                           margin=g, holds=bool(g >= 0))
    return out


def penalised(cost, margins) -> Array:
    """The feasibility rule (module doc) on a cost and the constraints' margins."""
    if not margins:
        return cost
    violation = sum(jnp.maximum(0.0, -g) for g in margins)
    return jnp.where(violation > 0, INFEASIBLE + violation, cost)
