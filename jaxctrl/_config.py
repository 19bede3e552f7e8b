"""Numerical precision of jaxctrl.

jaxctrl computes in float64 by default, for accuracy: importing the package switches on
`jax_enable_x64` unless the environment variable ``JAXCTRL_FLOAT32=1`` is set. Float32 stays
selectable per call (``simulate(..., dtype=jnp.float32)``) for throughput.
"""

import os

import jax

if os.environ.get("JAXCTRL_FLOAT32", "0") not in ("1", "true", "True"):
    jax.config.update("jax_enable_x64", True)


def default_float():
    """The floating dtype arrays are created with when none is given."""
    import jax.numpy as jnp

    return jnp.float64 if jax.config.jax_enable_x64 else jnp.float32
