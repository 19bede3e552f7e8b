"""XLA CPU compiler options for jaxctrl's compiled rollouts (fast path "xla_options").

- ``xla_cpu_use_fusion_emitters=False``: XLA's newer fusion emitter generates slower loops than
  the classic loop emitter for the fusions of a vmapped rollout (entry-wise scalar arithmetic,
  `concatenate`s of per-joint terms), in float64 and float32 alike.
- ``xla_cpu_prefer_vector_width=512``: LLVM may use 512-bit vectors where the CPU has them
  (AVX-512); a no-op elsewhere.

Small one-off calls (a tuner's first state: a few random draws) are compiled with
``xla_backend_optimization_level=1`` instead (`setup_options`): they run once, and their
compile time is what a user waits for.

They change how XLA generates code, not the arithmetic: results agree with the default
compilation to rounding (a chattering sliding-mode rollout amplifies rounding differences, as
it does between any two compilations). On other backends no options are passed; an option this
XLA does not know is left out with a `RuntimeWarning` (once per option).
"""

from __future__ import annotations

import functools
import warnings
from typing import Optional

import jax
import jax.numpy as jnp

_ROLLOUT = {"xla_cpu_prefer_vector_width": 512, "xla_cpu_use_fusion_emitters": False}
_SETUP = {"xla_backend_optimization_level": 1}


@functools.lru_cache(maxsize=8)
def _supported(name: str, value) -> bool:
    """Whether this XLA accepts the option (checked once, on a trivial function)."""
    try:
        jax.jit(lambda x: x + 1).lower(jnp.zeros(2)).compile({name: value})
    except Exception:  # an XLA without the option rejects it at compile time
        return False
    return True


def _wanted(options: dict, fast_paths) -> Optional[dict]:
    from . import resolve

    if not resolve(fast_paths).xla_options or jax.default_backend() != "cpu":
        return None
    kept = {k: v for k, v in options.items() if _supported(k, v)}
    for name in sorted(set(options) - set(kept)):
        _warn_unsupported(name)
    return kept or None


@functools.lru_cache(maxsize=None)
def _warn_unsupported(name: str) -> None:
    warnings.warn(f"jaxctrl.compiler_options: this XLA does not accept the option {name!r}; "
                  "compiling without it (the numbers are the same, the speed may not be)",
                  RuntimeWarning, stacklevel=3)


def compiler_options(dtype=None, fast_paths="auto") -> Optional[dict]:
    """The XLA compiler options jaxctrl compiles its rollouts with (None: XLA's defaults).

    dtype: the rollout's floating dtype (default: float64 when x64 is on, else float32); the
        options are the same for both today.
    fast_paths: the switch (`jaxctrl.fast_paths`); its `xla_options` decides.
    Pass them to your own compiled sweeps the same way:

        >>> import jax, jaxctrl
        >>> f = jax.jit(lambda x: x * 2, compiler_options=jaxctrl.compiler_options())
    """
    del dtype  # kept in the signature: a dtype-specific option may come back
    return _wanted(dict(_ROLLOUT), fast_paths)


def setup_options(dtype=None, fast_paths="auto") -> Optional[dict]:
    """XLA options for small calls that run once per run (see the module docstring)."""
    del dtype
    return _wanted(_SETUP, fast_paths)
