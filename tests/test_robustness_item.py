"""The adaptive laws' robustness item and the claims it judges."""

import numpy as np
import pytest

from jaxctrl.thesis import claims, robustness_item
from jaxctrl.thesis.items import TINY


@pytest.mark.slow  # ~15 s of rollouts: the judges' logic runs on fake rows by default
def test_the_laws_run_on_perturbed_plants_as_one_batch_and_are_judged():
    result = robustness_item.run(TINY, None)
    rows = result["rows"]
    assert len(rows) == 10 and all(r["failed"] == 0 and r["draws"] == 8 for r in rows)
    # the draws differ: the tail errors spread over the perturbed plants
    absmc = [r for r in rows if r["law"] == "absmc"]
    assert all(np.ptp(r["tail_rms"]) > 0 for r in absmc)
    # another seed draws other plants
    other = robustness_item.tail_errors("absmc", "single_link_ch2", (0.0,), 8, TINY.figure_t1, seed=1)
    assert not np.allclose(other[0], absmc[0]["tail_rms"])
    found = {c["id"]: c for c in claims.claims({"robustness.adaptive": result}, "tiny")}
    for cid in ("absmc_robust", "apidsmcb_robust"):
        assert found[cid]["verdict"] in claims.VERDICTS[:3] and found[cid]["seeds"] == 8
    assert "| absmc (adaptive) | single_link_ch2 | 0 |" in robustness_item.format_result(result, TINY)


def test_the_robustness_judge_on_given_rows():
    def row(law, adaptive, level, worst, failed=0):
        return dict(law=law, adaptive=adaptive, scenario="single_link_ch2", level=level, draws=8,
                    tail_rms=[worst] * 8, worst=worst, failed=failed)

    rows = [row("absmc", True, 0.0, 5e-3), row("absmc", True, 50.0, 2e-2), row("bsmc", False, 0.0, 3e-2)]
    found = {c["id"]: c for c in claims.claims({"robustness.adaptive": {"rows": rows}})}
    assert found["absmc_robust"]["verdict"] == "partly holds"  # 1 of 2 levels below 1e-2 rad
    assert "the fixed-gain bsmc: 0.03" in found["absmc_robust"]["evidence"]
    rows[1] = row("absmc", True, 50.0, 5e-3, failed=1)  # a failed rollout is not robust
    found = {c["id"]: c for c in claims.claims({"robustness.adaptive": {"rows": rows}})}
    assert found["absmc_robust"]["verdict"] == "partly holds"
