"""Validation helpers: clear `ValueError`s raised before any compilation.

Values that are tracers (inside `jit`/`vmap`/`grad`) cannot be inspected and are let through;
concrete values are checked and the error names the parameter and what was expected.
"""

from __future__ import annotations

from typing import Iterable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(x) -> bool:
    """True when `x` holds concrete values (not a JAX tracer)."""
    leaves = jax.tree_util.tree_leaves(x)
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in leaves)


def check_positive(owner: str, name: str, value) -> None:
    """Raise ValueError if a concrete `value` is not finite and > 0 everywhere."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    if arr.size == 0 or not np.all(np.isfinite(arr)) or not np.all(arr > 0):
        raise ValueError(
            f"{owner}: parameter '{name}' must be finite and > 0, got {arr.tolist()}"
        )


def check_nonnegative(owner: str, name: str, value) -> None:
    """Raise ValueError if a concrete `value` is negative or non-finite anywhere."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)) or not np.all(arr >= 0):
        raise ValueError(
            f"{owner}: parameter '{name}' must be finite and >= 0, got {arr.tolist()}"
        )


def check_shape(owner: str, name: str, value, shape: tuple[int, ...]) -> None:
    """Raise ValueError if `value` does not have `shape` (checked on the static shape)."""
    actual = tuple(np.shape(value))
    if actual != tuple(shape):
        raise ValueError(
            f"{owner}: parameter '{name}' must have shape {tuple(shape)}, got {actual}"
        )


def check_choice(owner: str, name: str, value, choices: Iterable[str]) -> None:
    """Raise ValueError if `value` is not one of `choices`."""
    choices = list(choices)
    if value not in choices:
        raise ValueError(
            f"{owner}: parameter '{name}' must be one of {choices}, got {value!r}"
        )


def check_unknown(owner: str, given: Iterable[str], allowed: Iterable[str]) -> None:
    """Raise ValueError naming any keyword in `given` that is not in `allowed`."""
    allowed = sorted(allowed)
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ValueError(
            f"{owner}: unknown parameter(s) {unknown}; valid parameters are {allowed}"
        )


def check_time_grid(owner: str, ts):
    """`ts` if it is strictly increasing, else an error naming `owner` (ValueError for a
    concrete grid; for a traced one, an `eqx.error_if` raised when the computation runs)."""
    message = f"{owner}: parameter 'ts' must be strictly increasing"
    if is_concrete(ts):
        if not np.all(np.diff(np.asarray(ts)) > 0):
            raise ValueError(message)
        return ts
    return eqx.error_if(ts, jnp.any(jnp.diff(ts) <= 0), message)
