"""The committed full run (docs/reproduction): its binding files, its claims over seeds, and
REPRODUCTION.md made from it."""

import json
import re
from pathlib import Path

from jaxctrl.thesis import claims
from jaxctrl.thesis.claim_catalogue import CLAIMS
from jaxctrl.thesis.claims import BEGIN, END

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "docs" / "reproduction"
KEYS = ("quote", "section", "rule", "test", "seeds", "verdict", "evidence")


def test_the_full_run_is_committed_with_every_claim():
    report = json.loads((RUN / "report.json").read_text())
    assert report["mode"] == "full"
    rows = json.loads((RUN / "claims.json").read_text())
    assert [r["quote"] for r in rows] == [c.quote for c in CLAIMS]  # every thesis claim
    for r in rows:
        assert all(k in r for k in KEYS), r
        assert r["verdict"] in ("holds", "partly holds", "does not hold", "not testable"), r
        assert r["preview"] is False
    # every claim judged on tunings has at least 5 seeds behind it, the scheduling data sets'
    # included (every seed's data sets, judged seed by seed)
    tuned = [r for r in report["claims"] if r["kind"] == "thesis" and r["verdict"] != "not testable"
             and r["item"].startswith(("study.", "weights."))]
    assert len(tuned) >= 10 and {"gauss2mf_least_error", "anfis_over_nn"} <= {r["id"] for r in tuned}
    assert all(r["seeds"] >= 5 for r in tuned), [(r["id"], r["seeds"]) for r in tuned if r["seeds"] < 5]
    seeds = {r["seed"] for r in report["results"]["study.scheduling"]["rows"]}
    assert len(seeds) >= 5
    # the report was made from every item, and the claims in it are the committed ones
    from jaxctrl.thesis.reproduce import ITEM_IDS

    assert set(report["items"]) == set(ITEM_IDS) and set(report["results"]) == set(ITEM_IDS)
    assert claims.claims_json(report["claims"]) == rows


def test_the_reports_figures_are_committed_and_small():
    text = (RUN / "report.md").read_text()
    figures = re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", text)
    assert len(figures) > 20 and all((RUN / f).is_file() for f in figures)
    size = sum(p.stat().st_size for p in RUN.rglob("*") if p.is_file())
    assert size < 12e6, f"docs/reproduction holds {size / 1e6:.1f} MB"


def test_reproduction_md_shows_the_committed_claims():
    doc = (ROOT / "REPRODUCTION.md").read_text()
    block = doc[doc.index(BEGIN) + len(BEGIN):doc.index(END)].strip()
    assert block == (RUN / "claims.md").read_text().strip()
    assert "*(preview)*" not in block  # no quick-mode verdict
