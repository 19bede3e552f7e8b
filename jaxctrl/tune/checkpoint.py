"""Tuning checkpoints without pickle.

A checkpoint is one file: a first line of JSON (the format tag, the run's signature, the
jaxctrl version, the iteration reached, the seconds spent, the history's lengths), then the
tuner state's leaves and the history arrays as `.npy` records. Loading reads the header as JSON and refuses anything whose tag is not jaxctrl's
before a byte of the rest is interpreted; the arrays are read into a skeleton built by the
caller (the fresh tuner state), so their number, shapes and dtypes are fixed by the code, not
by the file, and `np.load` runs with `allow_pickle=False`. A pickle (or any other file) placed
at the path is refused: nothing in it executes. Writes are atomic.
"""

from __future__ import annotations

import json
import os
import tempfile

import jax
import numpy as np

from .._version import __version__

FORMAT = "jaxctrl-checkpoint-2"
HISTORY_KEYS = ("best", "mean", "wall_s", "n_diverged", "n_infeasible")
_HEADER_LIMIT = 1 << 20  # the header is a few hundred bytes; a longer first line is not ours


def save(path, *, signature: str, next_iter: int, elapsed_s: float, compile_s: float,
         history: dict, state) -> None:
    """Write a checkpoint atomically (a reader sees the old file or the new one, never half)."""
    header = dict(format=FORMAT, jaxctrl_version=__version__, signature=signature,
                  next_iter=int(next_iter), elapsed_s=float(elapsed_s), compile_s=float(compile_s),
                  history=[k for k in HISTORY_KEYS])
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".ckpt-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write((json.dumps(header) + "\n").encode())
            for leaf in jax.tree_util.tree_leaves(state):
                np.save(fh, np.asarray(leaf), allow_pickle=False)
            for key in HISTORY_KEYS:
                np.save(fh, np.asarray(history[key]), allow_pickle=False)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def read_header(path) -> dict:
    """The checkpoint's JSON header; ValueError for a file that is not a jaxctrl checkpoint."""
    with open(path, "rb") as fh:
        return _header(fh, path)


def _header(fh, path) -> dict:
    line = fh.readline(_HEADER_LIMIT)
    try:
        header = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"tune.run: {str(path)!r} is not a jaxctrl checkpoint (format {FORMAT}); "
                         "refusing to read it - remove it or name another --checkpoint")
    return header


def load(path, signature: str, skeleton, n_iters: int):
    """(header, state, history) of the checkpoint at `path`, written by the run `signature`.

    `skeleton` is a state of the right structure (the tuner's fresh state): the file's arrays
    must match its leaves in shape and dtype.
    """
    with open(path, "rb") as fh:
        header = _header(fh, path)
        if header.get("signature") != signature:
            raise ValueError(f"tune.run: checkpoint {str(path)!r} was written by a different run "
                             "(tuner, objective, seed or iterations differ); remove it or drop resume")
        try:
            leaves, treedef = jax.tree_util.tree_flatten(skeleton)
            saved = [np.load(fh, allow_pickle=False) for _ in leaves]
            # the keys the file lists: a checkpoint from before "n_infeasible" still resumes
            listed = [k for k in header.get("history", HISTORY_KEYS) if k in HISTORY_KEYS]
            history = {k: np.load(fh, allow_pickle=False) for k in listed}
        except (ValueError, OSError, EOFError, RuntimeError) as err:
            raise ValueError(f"tune.run: checkpoint {str(path)!r} is damaged ({err}); remove it") from None
    if (any(h.shape != (n_iters,) for h in history.values())
            or any(np.shape(a) != np.shape(b) or np.asarray(a).dtype != np.asarray(b).dtype
                   for a, b in zip(saved, leaves))):
        raise ValueError(f"tune.run: checkpoint {str(path)!r} does not fit this run's tuner state "
                         "(shapes or dtypes differ); remove it")
    history.setdefault("n_infeasible", np.zeros(n_iters, dtype=np.int64))
    return header, jax.tree_util.tree_unflatten(treedef, saved), history
