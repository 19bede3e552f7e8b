"""The search space of a tuning problem: which array leaves of a controller, their bounds, the transform.

A tuned parameter is a part of one array leaf of the controller Module, chosen

- by name (sugar): `"Kp"` is the array field named `Kp` anywhere in the controller (outside
  its plant model), one value shared by every element (every joint); `"Kp[0]"` is element 0
  of it. A registered controller accepts the names of its gains (`controllers.gain_names`);
- by selector: a function from the controller to one array leaf or an indexed part of one
  (`lambda c: c.surface.Kp`, `lambda c: c.K_w[1]`, `lambda c: c.network.centres[:, 0]`), or
  to a sub-tree whose leaves are all arrays (`lambda c: c.network`): every selected element
  is tuned on its own.

Either way the choice is resolved once, when the objective is built, into a `Parameter`
(leaf index and element positions: hashable, no function kept), and `apply` writes theta into
a copy of the controller with `eqx.tree_at`. Tuners search a transformed vector z:

    z = log(theta)   for an element whose lower bound is > 0 (equal steps are equal relative
                     changes, the natural scale for gains spanning decades),
    z = theta        otherwise (gains that may be 0, network weights of either sign),

inside the box [encode(lo), encode(hi)]. `theta` is always in natural units.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .._addressing import Parameter, apply, from_name, from_selector, segments, tunable_names

__all__ = ["Parameter", "apply", "from_name", "from_selector", "segments", "tunable_names",
           "parse_params", "names", "starting_values", "parse_bounds", "encode", "decode", "named"]


def parse_params(owner: str, module, params, valid=None) -> tuple[Parameter, ...]:
    """`params` (names, or {name: selector}) into Parameters; no two may set the same element."""
    if isinstance(params, str):
        params = [p for p in params.split(",") if p.strip()]
    if isinstance(params, dict):
        parameters = []
        for name, selector in params.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"{owner}: the keys of 'params' must be non-empty names, got {name!r}")
            if isinstance(selector, str):
                parameters.append(dataclasses.replace(from_name(owner, module, selector, valid), name=name))
            else:
                parameters.extend(from_selector(owner, module, name, selector))
    else:
        parameters = [from_name(owner, module, str(p).strip(), valid) for p in params]
    if not parameters:
        raise ValueError(f"{owner}: parameter 'params' must name at least one gain"
                         + (f" of {list(valid)}" if valid else ""))
    seen: dict[tuple[int, int], str] = {}
    for p in parameters:
        for position in p.positions:
            other = seen.get((p.leaf, position))
            if other is not None:
                raise ValueError(f"{owner}: parameters {other!r} and {p.name!r} in 'params' set "
                                 "the same gain twice")
        for position in p.positions:
            seen[(p.leaf, position)] = p.name
    names = [p.name for p in parameters]
    if len(set(names)) != len(names) and not isinstance(params, dict):
        raise ValueError(f"{owner}: 'params' repeats a name: {names}")
    return tuple(parameters)


def names(parameters) -> tuple[str, ...]:
    """The parameter names, each once, in order."""
    return tuple(dict.fromkeys(p.name for p in parameters))


def starting_values(parameters, module, xp=np):
    """theta of the controller as it is (element 0 of the positions for a shared value);
    `xp=jnp` for traced controllers."""
    leaves = jax.tree_util.tree_leaves(module)
    parts = []
    for p in parameters:
        flat = xp.ravel(xp.asarray(leaves[p.leaf], dtype=float))
        index = np.asarray(p.positions[:1] if p.shared else p.positions)
        parts.append(flat[index])
    return xp.concatenate(parts)


def _default_pair(v: float, gain: bool) -> tuple[float, float]:
    if v > 0:
        return v / 10.0, v * 10.0
    if gain:
        return 0.0, 10.0
    spread = 10.0 * max(abs(v), 1.0)  # a weight of either sign: a wide linear box around it
    return v - spread, v + spread


def parse_bounds(owner: str, parameters, bounds, theta0, floors: dict) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as (lo, hi) arrays of natural values, one per element of theta.

    `bounds`: None, a dict {name: (lo, hi)} (missing names take the default), or a sequence of
    (lo, hi) pairs in the order of the parameter names. A pair's lo and hi are numbers or arrays
    of the parameter's shape. Default: [v / 10, 10 v] around a positive value v; a gain at 0
    gets [0, 10]; a selected leaf with any value <= 0 (weights of either sign) gets
    [v - 10 max(|v|, 1), v + 10 max(|v|, 1)] for every element.
    `floors`: {gain: ">= 0" or "> 0"}, the valid range of registered gains (parameters given
    by name).
    """
    order = names(parameters)
    if bounds is None:
        given = {}
    elif isinstance(bounds, dict):
        unknown = sorted(set(bounds) - set(order))
        if unknown:
            raise ValueError(f"{owner}: 'bounds' names {unknown}, which are not in 'params' {list(order)}")
        given = dict(bounds)
    else:
        pairs = list(bounds)
        if len(pairs) != len(order):
            raise ValueError(f"{owner}: 'bounds' must give one (lo, hi) per parameter "
                             f"({len(order)}: {list(order)}), got {len(pairs)}")
        given = dict(zip(order, pairs))
    lo, hi = [], []
    for p, start, stop in segments(parameters):
        values = theta0[start:stop]
        if p.name in given:
            pair = given[p.name]
            try:
                a, b = (np.broadcast_to(np.asarray(x, dtype=float), values.shape) for x in pair)
            except (TypeError, ValueError):
                raise ValueError(f"{owner}: bounds of {p.name!r} must be a pair (lo, hi) of numbers"
                                 f" (or of arrays of shape {p.shape}), got {pair!r}") from None
        else:
            # a selected leaf with any value <= 0 (network weights) gets linear boxes throughout
            gain = p.gain in floors or p.shared or bool(np.all(values > 0))
            a, b = (np.array(x) for x in zip(*[_default_pair(float(v), gain) for v in values]))
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or np.any(a >= b):
            shown = (float(a[0]), float(b[0])) if a.size == 1 else (a.tolist(), b.tolist())
            raise ValueError(f"{owner}: bounds of {p.name!r} must be finite with lo < hi, got {shown}")
        floor = floors.get(p.gain)
        if floor is not None and not np.all(a >= 0 if floor == ">= 0" else a > 0):
            raise ValueError(f"{owner}: lower bound of {p.name!r} must be {floor} (the gain's "
                             f"valid range), got {float(np.min(a))}")
        lo.append(a)
        hi.append(b)
    return np.concatenate(lo), np.concatenate(hi)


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


def named(parameters, theta) -> dict:
    """{name: float, or nested list of the parameter's shape} of a concrete theta."""
    theta = np.asarray(theta, dtype=float)
    out: dict = {}
    for p, start, stop in segments(parameters):
        if p.shared:
            out[p.name] = float(theta[start])
        else:
            value = theta[start:stop].reshape(p.shape)
            out.setdefault(p.name, []).append(float(value) if value.ndim == 0 else value.tolist())
    return {k: (v[0] if isinstance(v, list) and len(v) == 1 and _single(parameters, k) else v)
            for k, v in out.items()}


def _single(parameters, name) -> bool:
    return sum(1 for p in parameters if p.name == name) == 1
