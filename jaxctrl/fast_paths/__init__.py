"""The CPU fast paths: explicit implementations behind one switch.

Plants and controllers call the functions of `kernels` by name (`kernels.sincos`,
`kernels.solve`, `kernels.matvec`, ...); the loop and the solver take two explicit choices;
the batch evaluation of `jaxctrl.tune` takes three more. `FastPaths` says which of them are
on:

| path                   | what it does                                                      | where             |
|------------------------|-------------------------------------------------------------------|-------------------|
| `trig`                 | `kernels.sin`/`cos`/`sincos` as one argument reduction and         | `kernels.py`,     |
|                        | polynomials that XLA vectorises (batched rollouts only)           | `trig.py`         |
| `small_linalg`         | `kernels.solve` of n <= 3 by the adjugate, `kernels.matvec` as     | `kernels.py`      |
|                        | multiply-adds of entries, `kernels.rmatvec` as a multiply and sum |                   |
| `select_assembly`      | `kernels.vector`/`matrix` by selects, not stacks, and a solve's    | `kernels.py`      |
|                        | result joined by one minor-axis concatenate (batched only)         |                   |
| `entry_state`          | a batched rollout's state carried as one array per entry           | `entries.py`      |
| `entry_arithmetic`     | the controller's torque and the plant's qdd joint by joint, as     | `closed_loop.py`, |
|                        | lists of per-joint arrays (n <= 2)                                 | `controllers/`    |
| `unrolled_stages`      | Runge-Kutta stages laid out at trace time (`UnrolledERK`)          | `unrolled_erk.py` |
| `tie_last_stage`       | every leaf's update reads the last stage (buffer assignment)       | `unrolled_erk.py` |
| `scalar_tree`          | a `KinematicTree`'s recursive algorithms unrolled on scalars with  | `plants/`         |
|                        | its geometry folded, not on 6x6 arrays (batched only)              |                   |
| `computed_once`        | a `KinematicTree`'s joint transforms, D(q) and joint-force entries | `kernels.py`,     |
|                        | and its Cholesky substitutions each computed in one loop that its  | `plants/`         |
|                        | readers load, not copied into every reader (batched, 5+ joints)    |                   |
| `lanes`                | a device's rows padded to whole vectors of `lanes` rows            | `tune/batch.py`   |
| `chunk_rows`           | a device's rows evaluated in chunks of at most this many           | `tune/batch.py`   |
| `unbatched_single_row` | a batch of one row evaluated without `vmap`                        | `tune/batch.py`   |
| `xla_options`          | XLA CPU compiler options for the batch evaluations of `tune`       | `xla_options.py`  |

"trig", "select_assembly", "entry_state", "scalar_tree" and "computed_once" pay only when a rollout is one of a vmapped batch, which the caller
says: `simulate(..., batched=True)`; `tune.evaluate`, `tune.run` and `tune.gradients` do.
Each path gives the plain code's numbers to rounding (tested); what each one gained is in the
repository's `benchmarks/README.md`. A plant written in plain `jnp` works the same, without
the speed of `kernels`.

The switch: `fast_paths=` on `simulate` and `tune.objective` (and through the objective
`tune.run`, `tune.evaluate`, `tune.gradients`):

- "auto" (the default): `FastPaths()` on the CPU backend, `FastPaths.plain()` elsewhere (they
  were measured on CPUs only); the environment variable ``JAXCTRL_FAST_PATHS`` overrides
  "auto" for the process: ``0`` (plain everywhere) or ``1`` (on everywhere);
- True / False: all on / all off;
- a `FastPaths(...)`: any combination.

Example:
    >>> import jaxctrl
    >>> jaxctrl.fast_paths.resolve(False).trig
    False
    >>> jaxctrl.fast_paths.FastPaths(trig=False).small_linalg
    True
"""

from __future__ import annotations

import dataclasses
import os

import jax

ENV_VAR = "JAXCTRL_FAST_PATHS"


@dataclasses.dataclass(frozen=True)
class FastPaths:
    """Which fast paths are on (see the module docstring); hashable, a static option."""

    trig: bool = True
    small_linalg: bool = True
    select_assembly: bool = True
    entry_state: bool = True
    entry_arithmetic: bool = True
    unrolled_stages: bool = True
    tie_last_stage: bool = True
    scalar_tree: bool = True
    computed_once: bool = True
    lanes: int = 8
    chunk_rows: int = 2048
    unbatched_single_row: bool = True
    xla_options: bool = True

    def __post_init__(self):
        for name in ("trig", "small_linalg", "select_assembly", "entry_state", "entry_arithmetic",
                     "unrolled_stages", "tie_last_stage", "scalar_tree", "computed_once",
                     "unbatched_single_row", "xla_options"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"FastPaths: parameter '{name}' must be True or False, "
                                 f"got {getattr(self, name)!r}")
        if not isinstance(self.lanes, int) or isinstance(self.lanes, bool) or self.lanes < 1:
            raise ValueError(f"FastPaths: parameter 'lanes' must be an integer >= 1, got {self.lanes!r}")
        if not isinstance(self.chunk_rows, int) or isinstance(self.chunk_rows, bool) or self.chunk_rows < 0:
            raise ValueError("FastPaths: parameter 'chunk_rows' must be an integer >= 0 (0: no "
                             f"chunks), got {self.chunk_rows!r}")
        if self.chunk_rows and self.chunk_rows % self.lanes:
            raise ValueError(f"FastPaths: parameter 'chunk_rows' ({self.chunk_rows}) must be a "
                             f"multiple of 'lanes' ({self.lanes})")

    @classmethod
    def plain(cls) -> "FastPaths":
        """Every path off: the domain code as written, JAX's and diffrax's defaults."""
        return cls(trig=False, small_linalg=False, select_assembly=False, entry_state=False,
                   entry_arithmetic=False,
                   unrolled_stages=False,
                   tie_last_stage=False, scalar_tree=False, computed_once=False,
                   lanes=1, chunk_rows=0, unbatched_single_row=False, xla_options=False)

    def for_rollout(self, batched: bool, n_dof: int = 0) -> "FastPaths":
        """The paths that pay for one rollout: "trig", "select_assembly", "entry_state" and
        "scalar_tree" only in a batch (for one rollout XLA's scalar sin/cos beats the
        polynomial, a stack of a few scalars costs nothing, one array per entry only adds
        loops, and a URDF arm's scalar algebra, which XLA fuses into fast batched loops, has
        ten times the operations of its 6x6 arrays: a reverse-mode gradient of one rollout of
        the Panda builds in about 10 s rather than 60 s, benchmarks/README.md run 25; `tune`'s
        gradients turn "scalar_tree" off in batches too).

        An arm of more than `LARGE_ARM_DOF` joints (a URDF arm: thousands of operations per
        vector field) runs without "entry_state" and "unrolled_stages": with them XLA compiles
        four copies of the vector field: the unrolled stages run a large arm's batch a little
        faster but multiply its reverse-mode gradient's compile time, and the entries carried
        apart are fused into loops that recompute what they share (benchmarks/README.md, runs
        19 and 24).

        "computed_once" is on for arms of `COMPUTED_ONCE_DOF` joints or more: below that its
        extra loops cost what the recomputation saved (the Panda's sub-chains,
        benchmarks/README.md run 30)."""
        paths = self
        if n_dof > LARGE_ARM_DOF:
            paths = dataclasses.replace(paths, entry_state=False, unrolled_stages=False)
        if n_dof < COMPUTED_ONCE_DOF:
            paths = dataclasses.replace(paths, computed_once=False)
        if batched:
            return paths
        return dataclasses.replace(paths, trig=False, select_assembly=False, entry_state=False,
                                   scalar_tree=False, computed_once=False)


LARGE_ARM_DOF = 3
COMPUTED_ONCE_DOF = 5


def resolve(setting="auto", backend: str | None = None) -> FastPaths:
    """The `FastPaths` a `fast_paths=` setting stands for on `backend` (default: JAX's)."""
    if isinstance(setting, FastPaths):
        return setting
    if setting is True:
        return FastPaths()
    if setting is False:
        return FastPaths.plain()
    if setting == "auto":
        forced = os.environ.get(ENV_VAR, "").strip().lower()
        if forced in ("0", "false", "off", "plain"):
            return FastPaths.plain()
        if forced in ("1", "true", "on"):
            return FastPaths()
        backend = jax.default_backend() if backend is None else backend
        return FastPaths() if backend == "cpu" else FastPaths.plain()
    raise ValueError("fast_paths: must be 'auto', True, False or a jaxctrl.fast_paths.FastPaths, "
                     f"got {setting!r}")


from . import kernels as kernels  # noqa: E402
from .xla_options import compiler_options as compiler_options  # noqa: E402
