"""Execute the tour notebook at a reduced horizon."""

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "01_simulate.ipynb"


def test_tour_notebook_runs(monkeypatch):
    monkeypatch.setenv("JAXCTRL_NOTEBOOK_T1", "1.5")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "status 0" in outputs


SCHEDULING = NOTEBOOK.parent / "03_gain_scheduling.ipynb"


def test_gain_scheduling_notebook_runs(monkeypatch):
    monkeypatch.setenv("JAXCTRL_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(SCHEDULING, as_version=4)
    NotebookClient(nb, timeout=900, kernel_name="python3",
                   resources={"metadata": {"path": str(SCHEDULING.parent)}}).execute()
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "J_ANFIS" in outputs and "| Columns |" in outputs and "status 0" in outputs
