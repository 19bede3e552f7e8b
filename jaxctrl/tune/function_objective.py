"""Any pure function J(theta) on a box, with the tuners' interface of `Objective`."""

from __future__ import annotations

from typing import Callable

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array
from .objective import Objective, check_theta


class FunctionObjective(eqx.Module):
    """Any pure function J(theta) on a box, with the tuners' interface of `Objective`.

    For tuning something that is not a registered controller (or for testing tuners on closed
    forms). `log=True` searches log(theta) (every lower bound must then be > 0).
    """

    fn: Callable = eqx.field(static=True)
    lo: Array
    hi: Array
    params: tuple = eqx.field(static=True)
    log_mask: tuple = eqx.field(static=True)
    start: Array

    def __init__(self, fn, bounds, params=None, start=None, log=False):
        lo, hi = (np.asarray(b, dtype=float) for b in zip(*bounds))
        if lo.ndim != 1 or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(lo >= hi):
            raise ValueError(f"FunctionObjective: parameter 'bounds' must be finite (lo, hi) pairs "
                             f"with lo < hi, got {list(zip(lo.tolist(), hi.tolist()))}")
        if log and np.any(lo <= 0):
            raise ValueError("FunctionObjective: log=True needs every lower bound > 0")
        if not callable(fn):
            raise ValueError("FunctionObjective: parameter 'fn' must be a function of theta")
        self.fn = fn
        self.lo, self.hi = jnp.asarray(lo), jnp.asarray(hi)
        self.params = tuple(params) if params is not None else tuple(f"x{i}" for i in range(lo.size))
        if len(self.params) != lo.size:
            raise ValueError(f"FunctionObjective: {len(self.params)} names for {lo.size} bounds")
        self.log_mask = (bool(log),) * lo.size
        self.start = jnp.asarray(0.5 * (lo + hi) if start is None else start, dtype=float)

    @property
    def dim(self) -> int:
        return len(self.params)

    encode = Objective.encode
    decode = Objective.decode
    search_lo = Objective.search_lo
    search_hi = Objective.search_hi

    def named(self, theta) -> dict:
        return {n: float(v) for n, v in zip(self.params, np.asarray(theta))}

    @property
    def z0(self):
        return self.encode(jnp.clip(self.start, self.lo, self.hi))

    def __call__(self, theta) -> Array:
        check_theta(self, theta)
        value = jnp.asarray(self.fn(theta))
        return jnp.where(jnp.isfinite(value), value, jnp.inf)

    def search_cost(self, z) -> Array:
        return self(self.decode(z))

    def describe(self) -> str:
        return repr((getattr(self.fn, "__qualname__", repr(self.fn)), self.params,
                     np.asarray(self.lo).tolist(), np.asarray(self.hi).tolist()))
