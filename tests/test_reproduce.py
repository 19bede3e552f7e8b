"""`jaxctrl reproduce`: selection, resume, report, claims; the full quick run is slow."""

import dataclasses
import json

import pytest

from jaxctrl.cli import main
from jaxctrl.thesis import claims, items, reproduce, tables


def test_every_thesis_table_is_covered_and_selections_resolve():
    covered = {t for item in reproduce.ITEMS for t in item.tables}
    assert covered == set(tables())  # all 43, the input-data Table 4.8.1 included
    assert [i.id for i in reproduce.select(["4.8.3"])] == ["compare.4.8"]
    assert {i.chapter for i in reproduce.select(["chapter5"])} == {5}
    ch2 = [i.id for i in reproduce.select(["chapter2"])]
    assert "study.scheduling" in ch2 and "study.bsmc_levels" in ch2  # 2.6.1 comes with it
    assert reproduce.select(["all"]) == reproduce.ITEMS
    assert reproduce.select(["2.7.4", "chapter2"])[0].id == "study.single_pd_pid"  # thesis order
    with pytest.raises(ValueError, match="unknown selection '9.9'"):
        reproduce.select(["9.9"])
    assert reproduce.expected_seconds(reproduce.ITEMS, quick=True) < 15 * 60


def _fake_items(monkeypatch, calls, fail_on=None):
    def make(item_id, chapter):
        def run(mode, out):
            calls.append(item_id)
            if item_id == fail_on:
                raise KeyboardInterrupt
            return {"value": len(item_id), "mode": mode.name}

        return items.Item(item_id, chapter, f"fake {item_id}", (), run,
                          lambda r, m: f"value {r['value']}", (1.0, 2.0))

    fake = [make("a", 2), make("b", 4)]
    monkeypatch.setattr(reproduce, "ITEMS", fake)
    monkeypatch.setattr(reproduce, "ITEM_IDS", ["a", "b"])


def test_an_interrupted_run_resumes_with_the_finished_items(monkeypatch, tmp_path):
    calls = []
    _fake_items(monkeypatch, calls, fail_on="b")
    with pytest.raises(KeyboardInterrupt):
        reproduce.reproduce(["a", "b"], tmp_path, quick=True, progress=False)
    assert (tmp_path / "items" / "a.json").is_file() and not (tmp_path / "items" / "b.json").exists()
    calls.clear()
    _fake_items(monkeypatch, calls)
    report = reproduce.reproduce(["a", "b"], tmp_path, quick=True, progress=False)
    assert calls == ["b"] and report["resumed"] == ["a"]
    assert report["results"]["a"] == {"value": 1, "mode": "quick"}
    # another mode is another run: nothing is taken from the quick one
    calls.clear()
    reproduce.reproduce(["a"], tmp_path, quick=False, progress=False)
    assert calls == ["a"]
    text = (tmp_path / "report.md").read_text()
    assert "fake a" in text and "value 1" in text and "Chapter 2" in text
    assert json.loads((tmp_path / "report.json").read_text())["mode"] == "full"


def test_claims_verdicts_from_results():
    results = {
        "study.single_pd_pid": {"orderings": [
            {"claim": "single link PD / ga: J(ISTE) < J(ISE) < J(IATE)", "holds": True, "detail": {}},
            {"claim": "single link PID / ga: J(ISTE) < J(ISE) < J(IATE)", "holds": False, "detail": {}},
            {"claim": "single link ga ISTE: PID <= PD", "holds": True, "detail": {}}]},
        "compare.4.8": {"comparison": {"controllers": {
            "bsmc": {"mse": [1e-6] * 3, "tv": [10.0] * 3, "norm2": [5.0] * 3, "thesis": {}},
            "nnbsmc": {"mse": [2e-6] * 3, "tv": [20.0] * 3, "norm2": [4.0] * 3, "thesis": {}},
            "nnaobsmc": {"mse": [1e-5] * 3, "tv": [20.0] * 3, "norm2": [4.0] * 3,
                         "thesis": {"mse": {"table": "4.8.2", "values": [1e-18] * 3}}}}}},
    }
    found = {c["claim"]: c for c in claims.claims(results)}
    assert found["ISTE gives the smallest J, then ISE, then IATE"]["verdict"] == "partly holds"
    assert found["PID reaches a J <= PD's"]["verdict"] == "holds"
    nn = [c for k, c in found.items() if k.startswith("the NN variants reduce chattering (TV)")][0]
    assert nn["verdict"] == "does not hold" and "TV x2" in nn["evidence"]
    obs = [c for k, c in found.items() if k.startswith("the observer-based")][0]
    assert obs["verdict"] == "does not hold"  # x5 the full-state MSE
    mags = [c for k, c in found.items() if k.startswith("the MSE magnitudes")][0]
    assert mags["verdict"] == "does not hold"
    text = claims.format_claims(list(found.values()), "cmd")
    assert "| 1 |" in text and "**partly holds**" in text


def test_update_reproduction_replaces_only_the_claims_block(tmp_path):
    path = tmp_path / "REPRODUCTION.md"
    path.write_text("# Departures\n\nhand-written\n")
    claims.update_reproduction(path, "first")
    claims.update_reproduction(path, "second")
    text = path.read_text()
    assert text.startswith("# Departures") and "hand-written" in text
    assert "second" in text and "first" not in text and text.count(claims.BEGIN) == 1


def test_cli_reproduce_input_table(tmp_path, capsys):
    assert main(["reproduce", "9.9.9", "--out", str(tmp_path)]) == 2
    assert "unknown selection" in capsys.readouterr().err
    target = tmp_path / "REPRODUCTION.md"
    assert main(["reproduce", "4.8.1", "--quick", "--no-progress", "--out", str(tmp_path),
                 "--update-reproduction", str(target)]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "Gravitational constant" in report and "| g | Gravitational constant | 9.81 | 9.81 |" in report
    assert claims.BEGIN in target.read_text()
    assert "expected about" in capsys.readouterr().err


def test_tiny_mode_is_smaller_than_quick():
    for field in ("study_budget", "compare_t1", "figure_t1", "lab_t1"):
        assert getattr(items.TINY, field) <= getattr(items.QUICK, field) <= getattr(items.FULL, field)
    assert dataclasses.replace(items.QUICK).describe().startswith("quick")


@pytest.mark.slow
def test_quick_reproduction_of_everything(tmp_path):
    """`jaxctrl reproduce --quick`: every table beside the printed values, every claim judged.
    (JAXCTRL_REPRODUCE_OUT keeps the run, e.g. to update REPRODUCTION.md from it.)"""
    import os
    from pathlib import Path

    tmp_path = Path(os.environ.get("JAXCTRL_REPRODUCE_OUT", tmp_path))
    report = reproduce.reproduce(["all"], tmp_path, quick=True, progress=False,
                                 command="jaxctrl reproduce all --quick --out results/thesis")
    text = (tmp_path / "report.md").read_text()
    for table_id in tables():
        assert table_id in text, table_id
    assert len(report["claims"]) >= 12
    assert all(c["verdict"] in ("holds", "partly holds", "does not hold", "not testable")
               for c in report["claims"])
    assert len(list((tmp_path / "figures").glob("*.png"))) >= 15
