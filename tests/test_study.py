"""The thesis tuning study: its ordering checks and a reduced run."""

import numpy as np
import pytest

from jaxctrl.thesis import claims, study


def _row(**kw):
    base = dict(scenario="s", percent=None, best_params={}, thesis_j=None, thesis_table="x")
    return {**base, **kw}


def test_orderings_are_the_claim_tables_verdicts_on_the_study_rows():
    rows = [_row(controller=c, tuner=t, cost=k, best_cost=j)
            for c in ("pd", "pid")
            for (t, k, j) in [("nelder_mead", "iate", 3.0), ("nelder_mead", "ise", 2.0),
                              ("nelder_mead", "iste", 1.0), ("ga", "iate", 2.5), ("ga", "ise", 1.5),
                              ("ga", "iste", 1.2), ("pso", "iate", 2.0), ("pso", "ise", 2.5),
                              ("pso", "iste", 0.5)]]
    levels = [_row(controller="bsmc", tuner="pso", cost="iste", percent=p, best_cost=j)
              for p, j in [(0.0, 1.0), (10.0, 2.0), (20.0, 1.5)]]
    out = {o["section"] + " " + o["claim"][:30]: o for o in
           claims.study_verdicts({"single_pd_pid": rows, "bsmc_levels": levels})}
    iste = [o for o in out.values() if o["claim"].startswith("The tracking of robot manipulator by considering ISTE")]
    assert len(iste) == 1 and iste[0]["verdict"] == "holds"  # ISTE least in all 6 (controller, tuner)
    ga = [o for o in out.values() if o["claim"].startswith("GA tuning algorithm provides")][0]
    assert ga["verdict"] == "partly holds" and "4 of 6 pairs" in ga["evidence"]  # GA 1.2 > NM 1.0 on ISTE
    # no claim of the tables not run
    assert not any("2-DOF" in o["claim"] for o in out.values())
    assert all(o["verdict"] in ("holds", "partly holds", "does not hold") for o in out.values())


def test_study_validates_its_arguments():
    with pytest.raises(ValueError, match="unknown table"):
        study.run_study(tables=("chapter9",))
    with pytest.raises(ValueError, match="budget"):
        study.run_study(budget=3)
    with pytest.raises(ValueError, match="'seeds'"):
        study.run_study(seeds=0)


@pytest.mark.slow  # ~45 s of compiles; run_repeats' seeds are tested in test_tune_repeats
def test_a_tuning_over_seeds_reports_every_seed_and_the_median():
    one = study._tune("three_link_ch3", "pid", "iste", "pso", 15, 0.3, 0)
    three = study._tune("three_link_ch3", "pid", "iste", "pso", 15, 0.3, (0, 1, 2))
    assert three["seeds"] == [0, 1, 2] and len(three["best_costs"]) == 3
    assert three["best_cost"] == sorted(three["best_costs"])[1]  # the median seed
    # seed 0 of the batch is the single run of seed 0 (both from seed 0's random start)
    assert three["best_costs"][0] == pytest.approx(one["best_cost"], rel=1e-9)
    assert len(set(three["best_costs"])) == 3
    assert three["n_evals"] == one["n_evals"] == 15  # evaluations per seed, whatever the seeds


@pytest.mark.slow
def test_reduced_study_runs_and_prints_beside_the_thesis():
    res = study.run_study(budget=15, t1=1.2, tables=("two_link_pid",))
    assert len(res["two_link_pid"]) == 6  # 5 % (3.4.1) and 10 % (3.4.2)
    text = study.format_tables(res, claims.study_verdicts(res))
    assert "§3.6: Simulation results show that the ISTE" in text  # the Ch 3 ISTE claim, judged
    assert "3.4.1" in text and "3.4.2" in text and "0.5506" in text  # the thesis's IATE J beside ours


@pytest.mark.slow
def test_study_regenerates_the_scheduling_tables():
    res = study.run_study(budget=15, t1=1.2, tables=("scheduling",))
    rows = res["scheduling"]
    training = [r for r in rows if r["kind"] == "training"]
    assert {r["table"] for r in training} == {"2.6.1", "3.3.1"} and len(training) == 16
    comparison = [r for r in rows if r["kind"] == "comparison"]
    assert {r["table"] for r in comparison} == {"3.4.6", "3.5.5"} and len(comparison) == 10
    assert all(np.isfinite(r["J_ANFIS"]) and np.isfinite(r["J_NN"]) for r in comparison)
    assert "| 3.5.5 | 10.82 |" in study.format_tables(res)
