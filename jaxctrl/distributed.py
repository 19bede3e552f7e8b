"""Several processes, one tuning: JAX's multi-controller model.

Every process runs the same program (`jaxctrl tune ... --coordinator HOST:PORT --num-processes N
--process-id I`, or `initialize(...)` then `tune.run`); `jax.devices()` then lists the devices of
all processes, `tune.run` shards the population over all of them (each process evaluates the
rows on its own devices) and keeps the tuner state replicated, so that every process holds the
same result. On CPUs the cross-process collectives are gloo's.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def parse_coordinator(text: str) -> tuple[str, int]:
    """("host", port) from "HOST:PORT"; ValueError naming the flag otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--coordinator expects HOST:PORT (a port in 1..65535), got {text!r}")
    return host, int(port)


def check_arguments(coordinator, num_processes, process_id) -> None:
    """All three given (or none), the port well formed, 0 <= process_id < num_processes."""
    given = [v is not None for v in (coordinator, num_processes, process_id)]
    if any(given) and not all(given):
        raise ValueError("--coordinator, --num-processes and --process-id go together "
                         "(each process of the run gets all three)")
    if not any(given):
        return
    parse_coordinator(coordinator)
    if num_processes < 1:
        raise ValueError(f"--num-processes must be an integer >= 1, got {num_processes}")
    if not 0 <= process_id < num_processes:
        raise ValueError(f"--process-id must be in 0..{num_processes - 1}, got {process_id}")


def initialize(coordinator: str, num_processes: int, process_id: int) -> None:
    """Join the run coordinated at `coordinator` ("HOST:PORT", served by process 0) as
    `process_id` of `num_processes`: before anything has run on JAX's backend."""
    check_arguments(coordinator, num_processes, process_id)
    message = ("distributed.initialize: JAX's backend has already started in this process; "
               "call it first (before any computation)")
    try:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    except RuntimeError:  # JAX refuses the option once its backend runs
        raise ValueError(message) from None
    except Exception:  # a JAX without the option: its default collectives
        pass
    try:
        jax.distributed.initialize(coordinator_address=coordinator,
                                   num_processes=int(num_processes), process_id=int(process_id))
    except RuntimeError as error:
        if "before" in str(error) or "initialized" in str(error):
            raise ValueError(message) from error
        raise


def is_multiprocess() -> bool:
    """Whether this process is one of several in a multi-controller run."""
    return jax.process_count() > 1


def replicated(devices) -> NamedSharding:
    """The sharding that keeps a whole copy on each of `devices`."""
    return NamedSharding(Mesh(np.array(devices), ("population",)), PartitionSpec())


def replicate(tree, devices):
    """Every array leaf of `tree` (the same values in every process) as a global array
    replicated over `devices`, typed PRNG keys included."""
    sharding = replicated(devices)

    def one(x):
        if not isinstance(x, (jax.Array, np.ndarray, np.generic)):
            return x
        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
            data = jax.make_array_from_process_local_data(sharding, np.asarray(jax.random.key_data(x)))
            return jax.random.wrap_key_data(data, impl=jax.random.key_impl(x))
        return jax.make_array_from_process_local_data(sharding, np.asarray(x))

    return jax.tree_util.tree_map(one, tree)


def to_host(tree):
    """Array leaves as NumPy arrays (replicated global arrays hold a whole local copy)."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x) if isinstance(x, jax.Array) else x, tree)
