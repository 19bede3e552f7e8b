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
import math
import re
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..plants import AbstractPlant

_ADDRESS = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One tuned part of the controller: `positions` (flat, row-major) of array leaf `leaf`.

    `shared`: one value written to every position (a gain shared by all joints); otherwise
    one value per position, reported in the shape `shape`.
    """

    name: str
    leaf: int
    positions: tuple[int, ...]
    shape: tuple[int, ...]
    shared: bool
    gain: str | None = None  # the field name, where the parameter was given by name

    @property
    def size(self) -> int:
        return 1 if self.shared else len(self.positions)


def _leaves(module):
    return jax.tree_util.tree_leaves(module)


def _leaf_paths(module) -> list[str]:
    return [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(module)[0]]


def _is_array(x) -> bool:
    return isinstance(x, (jax.Array, np.ndarray, float, int, np.generic)) and not isinstance(x, bool)


class _Probe:
    """Stands in for array leaf `leaf` while a selector runs; indexing narrows `positions`."""

    def __init__(self, leaf: int, positions: np.ndarray):
        self.leaf, self.positions = leaf, positions

    def __getitem__(self, index):
        if isinstance(index, _Probe):
            raise TypeError("an array leaf cannot index another")
        return _Probe(self.leaf, self.positions[index])

    @property
    def shape(self):
        return self.positions.shape


def _probed(module):
    leaves, treedef = jax.tree_util.tree_flatten(module)
    probes = [_Probe(i, np.arange(np.size(x)).reshape(np.shape(x))) for i, x in enumerate(leaves)]
    return jax.tree_util.tree_unflatten(treedef, probes), leaves


def from_selector(owner: str, module, name: str, selector: Callable) -> list[Parameter]:
    """The Parameters a selector picks (one per array leaf it reaches), validated."""
    if not callable(selector):
        raise ValueError(f"{owner}: the selector of parameter {name!r} must be a function of the "
                         f"controller (e.g. lambda c: c.surface.Kp), got {selector!r}")
    probe, leaves = _probed(module)
    try:
        picked = selector(probe)
    except Exception as err:  # noqa: BLE001 - report which selector failed and why
        raise ValueError(f"{owner}: the selector of parameter {name!r} could not be applied to "
                         f"the controller: {type(err).__name__}: {err}") from None
    probes = jax.tree_util.tree_leaves(picked, is_leaf=lambda x: isinstance(x, _Probe))
    if not probes or not all(isinstance(p, _Probe) for p in probes):
        raise ValueError(f"{owner}: the selector of parameter {name!r} must return an array leaf "
                         f"of the controller (or an indexed part of one, or a sub-tree of them), "
                         f"got {type(picked).__name__}")
    out = []
    for p in probes:
        if not _is_array(leaves[p.leaf]) or not jnp.issubdtype(jnp.result_type(leaves[p.leaf]), jnp.floating):
            raise ValueError(f"{owner}: parameter {name!r} selects a leaf that is not a float "
                             f"array ({type(leaves[p.leaf]).__name__})")
        positions = np.asarray(p.positions)
        if positions.size == 0:
            raise ValueError(f"{owner}: the selector of parameter {name!r} selects no element")
        out.append(Parameter(name, p.leaf, tuple(int(i) for i in positions.reshape(-1)),
                             tuple(positions.shape), shared=False))
    return out


def tunable_names(module) -> dict[str, int]:
    """{field name: leaf index} of the float array fields outside the plant model(s), each
    name kept only where it occurs once (the names `from_name` accepts)."""
    flat = jax.tree_util.tree_flatten_with_path(module, is_leaf=lambda x: isinstance(x, AbstractPlant))[0]
    index = {jax.tree_util.keystr(p): i for i, p in enumerate(_leaf_paths(module))}
    counts: dict[str, list[int]] = {}
    for path, leaf in flat:
        if isinstance(leaf, AbstractPlant) or not _is_array(leaf) or not path:
            continue
        if not jnp.issubdtype(jnp.result_type(leaf), jnp.floating):
            continue
        last = path[-1]
        if isinstance(last, jax.tree_util.GetAttrKey):
            counts.setdefault(last.name, []).append(index[jax.tree_util.keystr(path)])
    return {k: v[0] for k, v in counts.items() if len(v) == 1}


def from_name(owner: str, module, name: str, valid=None) -> Parameter:
    """`"Kp"` (shared by every element) or `"Kp[0]"` (one element) of the field named Kp."""
    names = tunable_names(module)
    valid = tuple(valid) if valid is not None else tuple(names)
    match = _ADDRESS.match(name)
    if match is None or match.group(1) not in valid or match.group(1) not in names:
        hint = f" (a joint's element as e.g. '{valid[0]}[0]')" if valid else ""
        raise ValueError(f"{owner}: unknown gain {name!r} in 'params'; valid gains are "
                         f"{list(valid)}{hint}")
    leaf = names[match.group(1)]
    size = int(np.size(_leaves(module)[leaf]))
    if match.group(2) is None:
        return Parameter(name, leaf, tuple(range(size)), (), shared=True, gain=match.group(1))
    joint = int(match.group(2))
    if joint >= size:
        raise ValueError(f"{owner}: gain {name!r} names joint {joint}, the gain has elements "
                         f"0..{size - 1}")
    return Parameter(name, leaf, (joint,), (), shared=True, gain=match.group(1))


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


def starting_values(parameters, module) -> np.ndarray:
    """theta of the controller as it is (element 0 of the positions for a shared value)."""
    leaves = _leaves(module)
    out = []
    for p in parameters:
        flat = np.asarray(leaves[p.leaf], dtype=float).reshape(-1)
        out.extend([flat[p.positions[0]]] if p.shared else flat[list(p.positions)])
    return np.asarray(out, dtype=float)


def segments(parameters):
    """(parameter, start, stop) of each parameter's part of theta."""
    start = 0
    for p in parameters:
        yield p, start, start + p.size
        start += p.size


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


def apply(parameters, module, theta):
    """A copy of `module` with theta written into the parameters' leaves (eqx.tree_at)."""
    theta = jnp.asarray(theta)
    leaves = _leaves(module)
    updated: dict[int, jax.Array] = {}
    for p, start, stop in segments(parameters):
        current = updated.get(p.leaf)
        if current is None:
            current = jnp.asarray(leaves[p.leaf], dtype=jnp.result_type(leaves[p.leaf], theta))
        flat = current.reshape(-1)
        values = jnp.broadcast_to(theta[start], (len(p.positions),)) if p.shared else theta[start:stop]
        updated[p.leaf] = flat.at[np.asarray(p.positions)].set(values.astype(flat.dtype)).reshape(current.shape)
    order = sorted(updated)
    return eqx.tree_at(lambda m: [_leaves(m)[i] for i in order], module, [updated[i] for i in order])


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
