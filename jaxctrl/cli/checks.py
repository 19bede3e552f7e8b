"""Checks every subcommand makes before anything compiles: one `ValueError` naming the flag and
what it expects, which `jaxctrl.cli.main` prints as one line with exit code 2.

Output paths are checked without creating them: the nearest existing ancestor must be a
folder in which a file can be created (tried with a temporary file), and the path itself must not be a file where a folder is wanted (or the
other way round), so that a long run never ends in a traceback when it comes to write.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path


def _existing_ancestor(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path(".")


def _check_creatable(flag: str, path: Path, what: str) -> None:
    ancestor = _existing_ancestor(path)
    if ancestor != path and not ancestor.is_dir():
        raise ValueError(f"{flag} {path}: cannot create the {what} ({ancestor} is not a folder)")
    folder = ancestor if ancestor.is_dir() else ancestor.parent
    try:  # a real probe: permission bits say nothing for root, or on /proc and read-only mounts
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".jaxctrl-write-check-")
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise ValueError(f"{flag} {path}: cannot create the {what} in {folder} "
                         f"({err.strerror or err})") from None


def output_dir(flag: str, path) -> Path:
    """`path` as a folder that exists and is writable, or can be created."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {path}: is a file, a folder is expected")
    _check_creatable(flag, path, "folder")
    return path


def output_file(flag: str, path) -> Path:
    """`path` as a file that can be written (its folder exists or can be created)."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {path}: is a folder, a file is expected")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{flag} {path}: the file is not writable")
    _check_creatable(flag, path.parent if str(path.parent) else Path("."), "file's folder")
    return path


def positive(flag: str, value, *, allow_none: bool = True):
    """A finite number > 0 (or None when allowed)."""
    if value is None and allow_none:
        return value
    if value is None or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{flag} must be a finite number > 0, got {value}")
    return value


def at_least(flag: str, value, low: int, *, allow_none: bool = True):
    """An integer >= low (or None when allowed)."""
    if value is None and allow_none:
        return value
    if value is None or value < low:
        raise ValueError(f"{flag} must be an integer >= {low}, got {value}")
    return value


def step_within(dt, t1, default_t1=None, dt_flag="--dt", t1_flag="--t1") -> None:
    """dt and t1 finite and positive, and dt smaller than the horizon (t1, or the default)."""
    positive(dt_flag, dt)
    positive(t1_flag, t1)
    horizon = t1 if t1 is not None else default_t1
    if dt is not None and horizon is not None and dt >= horizon:
        raise ValueError(f"{dt_flag} ({dt:g}) must be smaller than the horizon {t1_flag} ({horizon:g})")
