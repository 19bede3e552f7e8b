"""The API reference (mkdocs-material + mkdocstrings) builds from the docstrings without a warning."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mkdocs")
pytest.importorskip("mkdocstrings_handlers.python")

ROOT = Path(__file__).resolve().parents[1]


def test_api_reference_builds_strictly_without_warnings(tmp_path):
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                          "-d", str(tmp_path / "site")], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=600)
    log = out.stdout + out.stderr
    assert out.returncode == 0, log[-3000:]
    assert "WARNING" not in log, log[-3000:]
    metrics = (tmp_path / "site" / "api" / "metrics" / "index.html").read_text()
    assert "step_info" in metrics and "settling_threshold" in metrics  # rendered from the code
    simulate = (tmp_path / "site" / "api" / "simulate" / "index.html").read_text()
    assert "to_pandas" in simulate
