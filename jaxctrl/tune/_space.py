"""The search space of a tuning problem: which gains, their bounds, and the transform.

A parameter name is either a gain of the controller (`"Kp"`: one value shared by every joint)
or one joint's element of it (`"Kp[0]"`, 0-based). Tuners search a transformed vector z:

    z = log(theta)   for a gain whose lower bound is > 0 (log space: equal steps are equal
                     relative changes, the natural scale for gains spanning decades),
    z = theta        for a gain whose lower bound is 0 (allowed only for gains that may be 0,
                     e.g. the PID integral gain),

inside the box [encode(lo), encode(hi)]. `theta` is always in natural units.
"""

from __future__ import annotations

import dataclasses
import math
import re

import jax.numpy as jnp
import numpy as np

from .. import controllers as _controllers

_ADDRESS = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclasses.dataclass(frozen=True)
class Address:
    """One tuned scalar: gain `gain`, all joints (`joint is None`) or one joint."""

    name: str
    gain: str
    joint: int | None


def parse_params(controller: str, params, n_dof: int) -> tuple[Address, ...]:
    """Validate `params` (names of the controller's gains) into addresses."""
    owner = f"tune: controller {controller!r}"
    if isinstance(params, str):
        params = [p for p in params.split(",") if p.strip()]
    params = [str(p).strip() for p in params]
    if not params:
        raise ValueError(f"{owner}: parameter 'params' must name at least one gain of "
                         f"{list(_controllers.gain_names(controller))}")
    valid = _controllers.gain_names(controller)
    addresses = []
    for p in params:
        match = _ADDRESS.match(p)
        if match is None or match.group(1) not in valid:
            raise ValueError(f"{owner}: unknown gain {p!r} in 'params'; valid gains are "
                             f"{list(valid)} (a joint's element as e.g. '{valid[0]}[0]')")
        joint = None if match.group(2) is None else int(match.group(2))
        if joint is not None and joint >= n_dof:
            raise ValueError(f"{owner}: gain {p!r} names joint {joint}, the plant has "
                             f"joints 0..{n_dof - 1}")
        addresses.append(Address(p, match.group(1), joint))
    seen = {}
    for a in addresses:
        for b in seen.values():
            overlap = a.gain == b.gain and (a.joint is None or b.joint is None or a.joint == b.joint)
            if overlap:
                raise ValueError(f"{owner}: parameters {b.name!r} and {a.name!r} in 'params' "
                                 "set the same gain twice")
        seen[a.name] = a
    return tuple(addresses)


def starting_values(addresses, gains: dict) -> np.ndarray:
    """The natural values of the addressed gains in `gains` (joint 0 for a shared gain)."""
    return np.array([float(np.asarray(gains[a.gain])[a.joint or 0]) for a in addresses])


def parse_bounds(controller: str, addresses, bounds, theta0, nonnegative) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as (lo, hi) arrays of natural values; default [theta0 / 10, 10 theta0].

    `bounds`: None, a dict {name: (lo, hi)} (missing names take the default), or a sequence of
    (lo, hi) pairs in the order of `params`.
    """
    owner = f"tune: controller {controller!r}"
    names = [a.name for a in addresses]
    defaults = [(v / 10.0, v * 10.0) if v > 0 else (0.0, 10.0) for v in theta0]
    if bounds is None:
        pairs = defaults
    elif isinstance(bounds, dict):
        unknown = sorted(set(bounds) - set(names))
        if unknown:
            raise ValueError(f"{owner}: 'bounds' names {unknown}, which are not in 'params' {names}")
        pairs = [bounds.get(n, d) for n, d in zip(names, defaults)]
    else:
        pairs = list(bounds)
        if len(pairs) != len(names):
            raise ValueError(f"{owner}: 'bounds' must give one (lo, hi) per parameter "
                             f"({len(names)}: {names}), got {len(pairs)}")
    lo, hi = [], []
    for name, address, pair in zip(names, addresses, pairs):
        try:
            a, b = (float(x) for x in pair)
        except (TypeError, ValueError):
            raise ValueError(f"{owner}: bounds of {name!r} must be a pair (lo, hi) of numbers, "
                             f"got {pair!r}") from None
        if not (math.isfinite(a) and math.isfinite(b)) or a >= b:
            raise ValueError(f"{owner}: bounds of {name!r} must be finite with lo < hi, got "
                             f"({a}, {b})")
        floor_ok = a >= 0 if address.gain in nonnegative else a > 0
        if not floor_ok:
            need = ">= 0" if address.gain in nonnegative else "> 0"
            raise ValueError(f"{owner}: lower bound of {name!r} must be {need} (the gain's "
                             f"valid range), got {a}")
        lo.append(a)
        hi.append(b)
    return np.array(lo), np.array(hi)


def encode(theta, log_mask):
    """Natural gains -> search coordinates z."""
    theta = jnp.asarray(theta)
    log_mask = jnp.broadcast_to(log_mask, theta.shape)
    return jnp.where(log_mask, jnp.log(jnp.where(log_mask, theta, 1.0)), theta)


def decode(z, log_mask):
    """Search coordinates z -> natural gains."""
    z = jnp.asarray(z)
    log_mask = jnp.broadcast_to(log_mask, z.shape)
    return jnp.where(log_mask, jnp.exp(jnp.where(log_mask, z, 0.0)), z)


def apply(addresses, gains: dict, theta) -> dict:
    """`gains` (per-joint arrays) with the addressed entries replaced by theta's values."""
    out = dict(gains)
    for k, a in enumerate(addresses):
        value = theta[k]
        if a.joint is None:
            out[a.gain] = jnp.full(jnp.shape(out[a.gain]), value)
        else:
            out[a.gain] = jnp.asarray(out[a.gain]).at[a.joint].set(value)
    return out
