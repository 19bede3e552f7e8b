"""What every benchmark records: the machine it ran on, and its JSON results file."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import jax


def machine() -> dict:
    """Platform, CPU count, JAX version and the devices JAX sees."""
    return dict(platform=platform.platform(), cpu_count=os.cpu_count(), jax=jax.__version__,
                devices=[str(d) for d in jax.devices()])


def write_results(results: dict, out) -> Path:
    """Write `results` as JSON to `out` (folders created) and return the path."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    return out
