"""JAX's CPU device count, set before the backend starts, through public configuration only.

`jax_num_cpu_devices` can be changed only until JAX runs its first computation; JAX then
refuses the update with a `RuntimeError`, which is how a started backend is recognised here.
"""

from __future__ import annotations

import os

import jax


def preset_cpu_devices() -> bool:
    """Whether the user chose a CPU device count in the environment (JAX_NUM_CPU_DEVICES, or
    XLA_FLAGS with --xla_force_host_platform_device_count)."""
    return ("JAX_NUM_CPU_DEVICES" in os.environ
            or "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""))


def set_cpu_devices(n: int) -> bool:
    """Ask JAX for `n` CPU devices; False when its backend has already started (the count is
    then fixed for this process)."""
    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except RuntimeError:
        return False
    return True
