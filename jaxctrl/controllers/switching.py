"""Switching (reaching-law) functions of the sliding-mode family.

    sign : sign(x)                                   (2.19)
    tanh : tanh(x)                                   (2.23), (2.25)
    sat  : tanh(x) for |x| >= 1, x for |x| < 1       (2.24) as printed (discontinuous at |x| = 1:
                                                      tanh(1) = 0.76)
    clip : x clipped to [-1, 1]                      (the usual continuous saturation)

Each controller applies the function to s / phi, phi the boundary-layer thickness.
"""

from __future__ import annotations

import jax.numpy as jnp

SWITCHING = ("sign", "tanh", "sat", "clip")


def switch(kind: str, x):
    """The switching function `kind` applied elementwise to x."""
    if kind == "sign":
        return jnp.sign(x)
    if kind == "tanh":
        return jnp.tanh(x)
    if kind == "sat":
        return jnp.where(jnp.abs(x) >= 1.0, jnp.tanh(x), x)
    if kind == "clip":
        return jnp.clip(x, -1.0, 1.0)
    raise ValueError(f"parameter 'switching' must be one of {list(SWITCHING)}, got {kind!r}")


def check_switching(value: str) -> None:
    """ValueError unless `value` names a switching function."""
    if value not in SWITCHING:
        raise ValueError(f"parameter 'switching' must be one of {list(SWITCHING)}, got {value!r}")
