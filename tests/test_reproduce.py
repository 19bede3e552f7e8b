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


def _tuning(controller, tuner, cost, j, percent=None):
    return dict(controller=controller, tuner=tuner, cost=cost, best_cost=j, percent=percent)


def test_claims_verdicts_from_results():
    # GA beats Nelder-Mead in 5 of 6 pairs; ISTE is least for every (controller, tuner)
    single = []
    for c, scale in (("pd", 2.0), ("pid", 1.0)):
        for k, base in (("iate", 1e-2), ("ise", 4e-3), ("iste", 1e-4)):
            single += [_tuning(c, "nelder_mead", k, base * scale), _tuning(c, "pso", k, 0.9 * base * scale),
                       _tuning(c, "ga", k, (1.1 if (c, k) == ("pd", "iate") else 0.5) * base * scale)]
    entry = lambda mse, tv, iqr, tail: dict(status=0, mse=[mse] * 3, tv=[tv] * 3, norm2=[1.0] * 3,  # noqa: E731
                                            tau_iqr=[iqr] * 3, tail_rms=[tail] * 3, thesis={})
    results = {
        "study.single_pd_pid": {"rows": single},
        "compare.4.8": {"comparison": {"controllers": {
            "bsmc": entry(1e-6, 10.0, 3.0, 1e-4), "nnbsmc": entry(2e-6, 20.0, 2.0, 1e-4),
            "nnaobsmc": entry(1e-5, 10.0, 1.0, 5e-3)}}},
    }
    found = {c["id"]: c for c in claims.claims(results, "quick")}
    assert found["ga_over_fminsearch"]["verdict"] == "partly holds"
    assert "5 of 6 pairs" in found["ga_over_fminsearch"]["evidence"]
    assert "Wilcoxon p = " in found["ga_over_fminsearch"]["evidence"]
    assert found["iste_minimum_ch2"]["verdict"] == "holds" and found["pid_over_pd"]["verdict"] == "holds"
    # NNAO: worse MSE, better TV on every link -> half of the comparisons
    assert found["observer_superior"]["verdict"] == "partly holds"
    assert found["less_variation"]["verdict"] == "holds"
    assert found["tracking_converges"]["verdict"] == "partly holds"  # 2 of 3 laws below 1e-3
    assert found["anfis_over_nn"]["verdict"] == "not run" and found["weights_offline_pso"]["verdict"] == "not run"
    assert all(c["preview"] for c in found.values() if c["verdict"] in claims.VERDICTS[:3])
    # over seeds, the pairs are tuning x seed
    seeded = [dict(r, best_costs=[r["best_cost"], r["best_cost"] * 1.01]) for r in single]
    over_seeds = {c["id"]: c for c in claims.claims({"study.single_pd_pid": {"rows": seeded}})}
    assert "10 of 12 pairs" in over_seeds["ga_over_fminsearch"]["evidence"]
    assert over_seeds["ga_over_fminsearch"]["seeds"] == 2
    # the same claims on the thesis's own tables: ISTE is not least in Table 2.7.1
    assert found["iste_minimum_ch2"]["printed_verdict"] == "partly holds"
    assert found["bsmc_over_pid"]["printed_verdict"] == "holds"
    text = claims.format_claims(list(found.values()), "cmd")
    assert "| 1 |" in text and "*(preview)*" in text and "Not run here" in text
    binding = claims.claims_json(list(found.values()))
    assert {"quote", "section", "rule", "test", "seeds", "verdict", "evidence"} <= set(binding[0])
    assert all(c["verdict"] in claims.VERDICTS for c in binding)


def test_every_quote_is_a_thesis_sentence_with_a_rule():
    from jaxctrl.thesis import claim_catalogue, claim_judges, printed_claims

    ids = [c.id for c in claim_catalogue.CLAIMS + claim_catalogue.EXTRAS]
    assert len(ids) == len(set(ids)) and len(claim_catalogue.CLAIMS) >= 20
    for c in claim_catalogue.CLAIMS:
        assert c.quote.endswith((".", "by")) and c.section and c.rule and c.measures
        assert callable(getattr(claim_judges, c.judge))
        assert not c.printed or callable(getattr(printed_claims, c.printed))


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
    assert len(report["claims"]) >= 20
    assert all(c["verdict"] in claims.VERDICTS for c in report["claims"])
    assert json.loads((tmp_path / "claims.json").read_text())
    assert len(list((tmp_path / "figures").glob("*.png"))) >= 15


def test_saved_reads_the_selected_items_of_a_finished_run(tmp_path):
    assert reproduce.saved(["chapter4"], tmp_path) is None
    offline = {"rows": [dict(law="nnaosmc", seeds=[0], from_zero=dict(J_test=2.0),
                             pretrained=[dict(J_test=1.0)])]}
    (tmp_path / "report.json").write_text(json.dumps(dict(
        mode="full", mode_description="full", results={"weights.offline": offline, "study.bsmc_levels": {"rows": []}},
        seconds={"weights.offline": 3.0, "study.bsmc_levels": 5.0})))
    got = reproduce.saved(["chapter4"], tmp_path)
    assert got["items"] == ["weights.offline"] and got["total_seconds"] == 3.0
    assert got["mode_object"] is items.FULL
    verdicts = {c["id"]: c["verdict"] for c in got["claims"]}
    assert verdicts["weights_offline_pso"] == "holds" and verdicts["ga_over_fminsearch"] == "not run"


def test_scheduling_judges_count_every_seed():
    from jaxctrl.thesis import claim_judges

    def training(seed, mf, rmse):
        return dict(kind="training", seed=seed, table="2.6.1", data_set="chapter2", mf=mf,
                    rmse={"Kp": rmse})

    # seed 0: gauss2mf least; seed 1: gaussmf least -> one of two flags, "partly holds"
    rows = [training(0, "gauss2mf", 0.1), training(0, "gaussmf", 0.2),
            training(1, "gauss2mf", 0.3), training(1, "gaussmf", 0.2)]
    row = claim_judges.gauss2mf_least_error({"study.scheduling": {"rows": rows}})
    assert row["seeds"] == 2 and row["verdict"] == "partly holds"
    assert "gauss2mf 1/2" in row["evidence"] and "gaussmf 1/2" in row["evidence"]
    # ANFIS better at every (seed, level) pair, 8 pairs -> the Wilcoxon test applies
    comp = [dict(kind="comparison", seed=s, table="3.4.6", level=float(l), J_pso=1.0,
                 J_NN=2.0 + l, J_ANFIS=1.0 + 0.1 * l) for s in (0, 1) for l in range(4)]
    row = claim_judges.anfis_over_nn({"study.scheduling": {"rows": comp}})
    assert row["seeds"] == 2 and row["verdict"] == "holds" and "8 of 8 pairs" in row["evidence"]
    comp[0]["J_ANFIS"] = 10.0  # one seed's level lost
    row = claim_judges.anfis_over_nn({"study.scheduling": {"rows": comp}})
    assert row["verdict"] == "partly holds" and "seed 0" in row["evidence"]
