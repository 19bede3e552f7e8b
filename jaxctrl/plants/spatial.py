"""Spatial (6D) algebra for rigid-body trees, in Featherstone's conventions.

A spatial motion vector is [angular; linear] (omega, v_O) in a body's coordinates, a spatial force
[moment; force]. The Plucker transform from frame A to frame B, with E the rotation taking A's
coordinates to B's and r the position of B's origin in A's coordinates, is

    X = [[E, 0], [-E [r]x, E]],     and forces transform by X^-T, so that a force in B goes back
                                    to A as X^T f.

The spatial inertia of a body of mass m, centre of mass c and rotational inertia I_c about the
centre of mass (all in the body's coordinates) is

    I = [[I_c + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]].

(R. Featherstone, Rigid Body Dynamics Algorithms, 2008, ch. 2.) Plain `jnp`: every function works
under jit, vmap, grad and jvp.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..fast_paths import kernels


def skew(v):
    """[v]x, the 3x3 matrix with [v]x w = v x w."""
    zero = jnp.zeros_like(v[0])
    return jnp.stack([jnp.stack([zero, -v[2], v[1]]),
                      jnp.stack([v[2], zero, -v[0]]),
                      jnp.stack([-v[1], v[0], zero])])


def axis_rotation(axis, angle):
    """Rodrigues: the rotation by `angle` about the unit vector `axis`."""
    s, c = kernels.sincos(angle)
    k = skew(axis)
    return jnp.eye(3, dtype=k.dtype) + s * k + (1 - c) * (k @ k)


def plucker(E, r):
    """The 6x6 motion transform X(E, r) (module docstring)."""
    zero = jnp.zeros((3, 3), dtype=E.dtype)
    return jnp.block([[E, zero], [-E @ skew(r), E]])


def cross_motion(v):
    """v x (the motion cross product as a 6x6 matrix): [[w]x, 0], [[v]x, [w]x]]."""
    w, lin = skew(v[:3]), skew(v[3:])
    return jnp.block([[w, jnp.zeros_like(w)], [lin, w]])


def cross_force(v):
    """v x* = -(v x)^T, the cross product of a motion with a force."""
    return -cross_motion(v).T


def inertia_tensor(moments):
    """The symmetric 3x3 tensor of (ixx, iyy, izz, ixy, ixz, iyz)."""
    ixx, iyy, izz, ixy, ixz, iyz = (moments[i] for i in range(6))
    return jnp.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def spatial_inertia(mass, com, inertia_com):
    """The 6x6 spatial inertia at the body origin (module docstring); inertia_com is 3x3 about
    the centre of mass, in the body's axes."""
    c = skew(com)
    return jnp.block([[inertia_com + mass * (c @ c.T), mass * c],
                      [mass * c.T, mass * jnp.eye(3, dtype=c.dtype)]])
