"""Is a tuned optimum a property of the closed loop, or of the integrator's step?

A tuner sees the closed loop only through RK4 at the scenario's dt. Gains that drive the loop
near the step's stability limit (a high-gain integrator limit cycle, a chattering switch) can
score a very small cost that a finer step does not reproduce. `step_check(objective, theta)`
re-runs theta at dt, dt/2 and dt/10 (every scenario of the objective's batch), sampling at the
original dt grid, and compares at each step

    cost          the objective's cost (its aggregate over the batch, constraints not applied)
    peak_torque   max over joints, samples and scenarios of |tau|
    tail_error    max over joints and scenarios of the tail RMS error (`tune.tracking`)

with their relative change against the finest step, |x(h) - x(dt/10)| / |x(dt/10)|. The point is
"resolved" when every run stays finite, the cost changes by at most `cost_tolerance` (10 %) and
the peak torque by at most `torque_tolerance` (50 %) at dt.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .objective import at_step
from .tracking import TAIL

FACTORS = (1, 2, 10)
COST_TOLERANCE, TORQUE_TOLERANCE = 0.1, 0.5


def _subsampled(traj, every):
    """The trajectory at every `every`-th sample (arrays with the time axis first)."""
    n = traj.ts.shape[0]
    return jax.tree_util.tree_map(lambda a: a[::every] if jnp.ndim(a) and a.shape[0] == n else a, traj)


def _measures(objective, theta, factor):
    """(cost, peak torque, tail error) of theta at dt / factor over the objective's batch, the
    scenarios in one vmapped rollout."""
    from ..simulate import simulate

    controller = objective.controller_for(np.asarray(theta, dtype=float))

    def one(scenario):
        # samples on the original dt grid: the peak torque is seen at every step of dt
        traj = simulate(at_step(scenario, factor), controller, solver=objective.solver,
                        save_every=factor, dtype=objective.dtype,
                        batched=objective.n_scenarios > 1)
        cost = objective.cost_of(_subsampled(traj, objective.save_every))
        e, tau = traj.error, traj.tau
        ok = traj.ok & jnp.all(jnp.isfinite(e)) & jnp.all(jnp.isfinite(tau))
        tail = e[int((1.0 - TAIL) * e.shape[0]):]
        rms = jnp.max(jnp.sqrt(jnp.mean(tail**2, axis=0)))
        return cost, jnp.where(ok, jnp.max(jnp.abs(tau)), jnp.inf), jnp.where(ok, rms, jnp.inf)

    if objective.n_scenarios == 1:
        measures = one(jax.tree_util.tree_map(lambda x: x[0], objective.scenarios))
        costs, peaks, tails = (m[None] for m in measures)
    else:
        costs, peaks, tails = jax.jit(jax.vmap(one))(objective.scenarios)
    return (float(objective.aggregated(costs)), float(jnp.max(peaks)), float(jnp.max(tails)))


def _relative(values):
    fine = values[-1]
    out = []
    for v in values:
        if not (np.isfinite(v) and np.isfinite(fine)):
            out.append(float("inf"))
        else:
            out.append(float(abs(v - fine) / max(abs(fine), 1e-300)) if v != fine else 0.0)
    return out


def step_check(objective, theta, factors=FACTORS, cost_tolerance: float = COST_TOLERANCE,
               torque_tolerance: float = TORQUE_TOLERANCE) -> dict:
    """The step-size check of theta (natural values) on `objective` (module doc):

        {"dt": [...], "cost": [...], "peak_torque": [...], "tail_error": [...],
         "relative_change": {"cost": [...], "peak_torque": [...], "tail_error": [...]},
         "cost_tolerance", "torque_tolerance", "resolved": bool}

    one entry per step, coarsest (dt) first; relative changes against the finest."""
    factors = tuple(int(f) for f in factors)
    if not factors or factors[0] != 1 or any(b <= a for a, b in zip(factors, factors[1:])):
        raise ValueError(f"tune.step_check: parameter 'factors' must start at 1 and increase, got {factors}")
    for name, tol in (("cost_tolerance", cost_tolerance), ("torque_tolerance", torque_tolerance)):
        if not (np.isfinite(tol) and tol > 0):
            raise ValueError(f"tune.step_check: parameter '{name}' must be > 0, got {tol!r}")
    runs = [_measures(objective, theta, f) for f in factors]
    cost, peak, tail = (list(x) for x in zip(*runs))
    change = {"cost": _relative(cost), "peak_torque": _relative(peak), "tail_error": _relative(tail)}
    finite = all(np.isfinite(v) for v in cost + peak + tail)
    resolved = bool(finite and change["cost"][0] <= cost_tolerance
                    and change["peak_torque"][0] <= torque_tolerance)
    dt = float(objective.scenarios.dt)
    return {"dt": [dt / f for f in factors], "cost": cost, "peak_torque": peak, "tail_error": tail,
            "relative_change": change, "cost_tolerance": float(cost_tolerance),
            "torque_tolerance": float(torque_tolerance), "resolved": resolved}


def advice(name: str, check: dict) -> str | None:
    """The CLI's warning for an unresolved optimum, or None."""
    if check["resolved"]:
        return None
    c, t = check["relative_change"]["cost"][0], check["relative_change"]["peak_torque"][0]
    fine = check["dt"][-1]
    return (f"warning: {name}'s best point is not resolved by the integrator: at dt = "
            f"{check['dt'][0]:g} s its cost differs by {100 * c:.3g} % and its peak torque by "
            f"{100 * t:.3g} % from dt = {fine:g} s (tolerances {100 * check['cost_tolerance']:g} % "
            f"and {100 * check['torque_tolerance']:g} %). Tune with a smaller --dt, a "
            "--max-torque-rate constraint, or a larger boundary layer (phi).")
