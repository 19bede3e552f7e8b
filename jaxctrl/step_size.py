"""A fixed step for an arm's own friction: the stiffness a URDF's joint damping brings.

A URDF's `<dynamics damping>` on a light link is a fast mode of the plant itself: the joint's
velocity decays at the rate b / J. On the xArm7's wrist (damping 2 N m s, about 1.4e-4 kg m^2
seen by the joint) the fastest is 1.5e4 /s, and RK4 at 1 ms (stable for rates up to 2.785 /
dt) diverges the moment the controller stops cancelling the friction exactly: a torque at its
limit, or a model 10 % off. The rate of the fastest such mode is the largest eigenvalue of
D(q)^-1 B, B = dF/dqd at rest (the viscous friction; c / eps for a smoothed Coulomb term).

`friction_step` is the step `scenarios.make("joint_tracking", plant=arm)` takes: 1 ms, or the
largest step of the 1-2-5 series (5e-4, 2e-4, 1e-4, 5e-5, ...) with dt * rate <= `DAMPED`, at
which every step damps that mode by at least a third (RK4's amplification at -2 is 1/3). Each
of them divides 1 ms, so a digital loop sampled at 1 kHz or slower still samples at whole
steps.

Example:
    >>> import jaxctrl
    >>> arm = jaxctrl.plants.robot("xarm7")                               # doctest: +SKIP
    >>> jaxctrl.step_size.friction_step(arm)                               # doctest: +SKIP
    0.0001
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

DAMPED = 2.0  # dt * rate; RK4's real stability interval ends at 2.785


def middle_of_ranges(plant) -> np.ndarray:
    """The middle of each joint's position range (0 where a joint has no limits)."""
    n = plant.n_dof
    limits = np.asarray(getattr(plant, "position_limits", np.full((n, 2), np.nan)), dtype=float)
    lower, upper = limits.T
    return np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)


def damping_rate(plant, B, q=None) -> float:
    """The rate (1/s) of the fastest mode a velocity feedback -B qd gives the arm at q (default:
    the middle of the ranges): the largest eigenvalue of D(q)^-1 B, B symmetrised. NaN where it
    cannot be evaluated (traced parameters, a singular D)."""
    q = middle_of_ranges(plant) if q is None else np.asarray(q, dtype=float)
    try:
        B = np.asarray(B, dtype=float)
        D = np.asarray(plant.mass_matrix(jnp.asarray(q)), dtype=float)
        L = np.linalg.cholesky(0.5 * (D + D.T))
        # D^-1 B is similar to L^-1 B L^-T, symmetric for a symmetric B
        M = np.linalg.solve(L, np.linalg.solve(L, 0.5 * (B + B.T)).T)
        rate = float(np.max(np.linalg.eigvalsh(0.5 * (M + M.T))))
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError,
            np.linalg.LinAlgError):
        return float("nan")
    return rate if np.isfinite(rate) else float("nan")


def _nominal(plant, q, index):
    """The loaded arm's rate (`KinematicTree.nominal_rates`) for q = None; else NaN."""
    rates = getattr(plant, "nominal_rates", None)
    return float(rates[index]) if rates is not None and q is None else float("nan")


def inverse_inertia(plant, q=None) -> float:
    """lambda_max(D(q)^-1) (1/(kg m^2) on revolute joints), `damping_rate` of a unit feedback;
    where the parameters are traced, that of the arm as loaded (`plants.from_urdf`), else NaN."""
    rate = damping_rate(plant, np.eye(plant.n_dof), q)
    return rate if np.isfinite(rate) else _nominal(plant, q, 1)


def friction_rate(plant, q=None) -> float:
    """The rate (1/s) of the arm's fastest friction mode at q (default: the middle of the
    ranges): `damping_rate` with B = dF/dqd at qd = 0. 0 for a frictionless arm. Where the
    parameters are traced, the rate of the arm as loaded (`plants.from_urdf` keeps it); NaN
    where neither can be had (a traced plant built otherwise, a singular D)."""
    try:
        B = np.asarray(jax.jacfwd(plant.friction)(jnp.zeros(plant.n_dof)), dtype=float)
    except (jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return _nominal(plant, q, 0)
    if not np.any(B):
        return 0.0
    rate = damping_rate(plant, B, q)
    return rate if np.isfinite(rate) else _nominal(plant, q, 0)


def friction_step(plant, q=None, default: float = 1e-3) -> float:
    """`default`, or the largest step of the 1-2-5 series below it with dt * `friction_rate`
    <= `DAMPED` (module docstring); `default` where the rate cannot be evaluated."""
    rate = friction_rate(plant, q)
    if not np.isfinite(rate) or default * rate <= DAMPED:
        return default
    limit = DAMPED / rate
    exponent = math.floor(math.log10(limit))
    for digit in (5, 2, 1):
        dt = float(f"{digit}e{exponent}")  # the decimal literal, not digit * 10.0**exponent
        if dt <= limit:
            return dt
    return float(f"1e{exponent}")
