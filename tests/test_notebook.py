"""Execute the notebooks at reduced size."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

FOLDER = Path(__file__).resolve().parents[1] / "notebooks"


def _execute(name, monkeypatch, timeout, **env) -> str:
    """Run notebook `name` with `env` set and return its code cells' text output."""
    for key, value in {"MPLBACKEND": "Agg", **env}.items():
        monkeypatch.setenv(key, value)
    nb = nbformat.read(FOLDER / name, as_version=4)
    NotebookClient(nb, timeout=timeout, kernel_name="python3",
                   resources={"metadata": {"path": str(FOLDER)}}).execute()
    return "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))


def test_tour_notebook_runs(monkeypatch):
    assert "status 0" in _execute("01_simulate.ipynb", monkeypatch, 600, JAXCTRL_NOTEBOOK_T1="1.5")


@pytest.mark.slow  # ~55 s; the tour notebook stays in the default suite
def test_gain_scheduling_notebook_runs(monkeypatch):
    outputs = _execute("06_gain_scheduling.ipynb", monkeypatch, 900, JAXCTRL_NOTEBOOK_SMALL="1")
    assert "J_ANFIS" in outputs and "| Columns |" in outputs and "status 0" in outputs


# the chapter notebooks run with the slow checks (the default suite's 15 minutes); the tour
# notebook above stays in the default suite
@pytest.mark.slow
@pytest.mark.parametrize("chapter, expected", [
    (2, "disturbance rejection capacity"), (3, "3.5.1"), (4, "4.8.3"), (5, "(5.77)")])
def test_chapter_notebooks_run(chapter, expected, monkeypatch, tmp_path):
    outputs = _execute(f"0{chapter}_chapter{chapter}.ipynb", monkeypatch, 900,
                       JAXCTRL_NOTEBOOK_SMALL="1", JAXCTRL_NOTEBOOK_OUT=str(tmp_path))
    assert "figures/" in outputs and "items," in outputs  # figures drawn, items run
    report = (tmp_path / f"chapter{chapter}_small" / "report.md").read_text()
    assert expected in report


@pytest.mark.slow  # the Panda's PSO and gradient compiles: minutes
def test_any_arm_notebook_runs(monkeypatch):
    pytest.importorskip("yourdfpy")
    outputs = _execute("07_any_arm.ipynb", monkeypatch, 1800, JAXCTRL_NOTEBOOK_SMALL="1")
    assert "9 joints" in outputs and "pso: ISTE" in outputs and "gradient: ISTE" in outputs
    assert "status 0; tail RMS error" in outputs
