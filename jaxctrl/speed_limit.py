"""A servo's speed limit: no joint turns faster than v_i (the RMCS-220X's 10 RPM, §4.8.2).

`scenarios.make(..., speed_limit=v)` (rad/s, or m/s for a prismatic joint; a scalar or one
value per joint). A geared servo's speed governor holds a joint at its limit: while
|qd_i| >= v_i and the arm's acceleration would drive it faster, the joint is held at that
speed (qdd_i = 0) and the others move under the constraint's reaction. With the held set A,
the unconstrained acceleration a = D^-1 (tau - C qd - G - F) and M = D^-1,

    qdd = a + M S lam,    (M S lam)_A = -a_A,    i.e.  lam_A = -(M_AA)^-1 a_A

(the Lagrange multiplier of qdd_A = 0: Gauss's principle, the least change of a in the D
metric). The fixed-step rollout then clips each joint's speed to its limit after every step,
which removes the overshoot of the step on which a joint reaches it: the recorded speed never
exceeds the limit. The governor's torque is the servo's own; `Trajectory.tau` stays the
controller's.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from ._custom_types import Array

RPM = 2.0 * math.pi / 60.0  # rad/s per revolution per minute: RMCS-220X 10 RPM = 10 * RPM


def governed_acceleration(mass_matrix: Array, qd: Array, qdd: Array, limit: Array) -> Array:
    """qdd with the joints at their speed limit, driven outward, held (module doc)."""
    held = (jnp.abs(qd) >= limit) & (qdd * jnp.sign(qd) > 0)
    inverse = jnp.linalg.inv(mass_matrix)
    n = qd.shape[0]
    # M_AA on the held block, the identity elsewhere: lam is zero off A
    block = jnp.where(held[:, None] & held[None, :], inverse, jnp.eye(n, dtype=inverse.dtype))
    lam = jnp.where(held, jnp.linalg.solve(block, jnp.where(held, -qdd, 0.0)), 0.0)
    return qdd + inverse @ lam


def clipped_speed(qd: Array, limit: Array) -> Array:
    """qd with each joint's speed clipped to [-limit, limit]."""
    return jnp.clip(qd, -limit, limit)
