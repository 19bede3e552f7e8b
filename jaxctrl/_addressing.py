"""Addresses of parts of a Module's array leaves: by field name or by selector.

A `Parameter` names `positions` (flat, row-major) of one array leaf, found once, outside any
trace, from a field name (`"Kp"`: the float array field of that name, outside the plant
models, every element sharing one value; `"Kp[0]"`: element 0) or from a selector (a function
of the Module returning a leaf, an indexed part of one, or a sub-tree of leaves: every selected
element its own value). `apply` writes a flat vector into a copy of the Module with
`eqx.tree_at`. Used by the tuners' search space (`jaxctrl.tune`) and the scheduled controllers.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .plants import AbstractPlant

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



def segments(parameters):
    """(parameter, start, stop) of each parameter's part of the flat vector."""
    start = 0
    for p in parameters:
        yield p, start, start + p.size
        start += p.size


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
