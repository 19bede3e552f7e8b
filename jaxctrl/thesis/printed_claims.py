"""The thesis's claims asked of its own printed tables (`Claim.printed`): does the thesis's data
support its sentence? Each function takes the tables and returns dict(verdict, evidence), with
the same rules as `claim_judges` (the paired rule, the count rule)."""

from __future__ import annotations

import numpy as np

from .claim_judges import _g, count_verdict, iste_least, paired, trend_steps

J_ROW = "objective function value (j)"
# the single link's 10 % tables: (tuner, controller) -> table
SINGLE = {("nelder_mead", "pd"): "2.3.1", ("nelder_mead", "pid"): "2.3.2", ("ga", "pd"): "2.3.3",
          ("ga", "pid"): "2.3.4", ("pso", "pd"): "2.7.1", ("pso", "pid"): "2.7.2"}
CRITERIA = ("IATE", "ISE", "ISTE")
NN_TABLES = {"mse": ("4.5.1", "4.8.2", "4.12.1", "5.5.1", "5.9.1", "5.13.1"),
             "tv": ("4.8.3", "4.12.2", "5.5.2", "5.9.2", "5.13.2"),
             "norm": ("4.8.4", "4.12.3", "5.5.3", "5.9.3", "5.13.3")}


def _j(tables, tid) -> dict:
    """{criterion: printed J} of a criterion table."""
    t = tables[tid]
    row = next(r for r in t["rows"] if r["label"].lower() == J_ROW)
    return dict(zip(t["columns"], row["values"]))


def _out(result):
    return None if result is None else dict(verdict=result["verdict"], evidence=result["evidence"])


def ga_over_fminsearch(tables):
    keys = [(c, k) for c in ("pd", "pid") for k in CRITERIA]
    return _out(paired([_j(tables, SINGLE["ga", c])[k] for c, k in keys],
                       [_j(tables, SINGLE["nelder_mead", c])[k] for c, k in keys],
                       [f"{c} {k}" for c, k in keys], "Tables 2.3.1-2.3.4"))


def pid_over_pd(tables):
    keys = [(t, k) for t in ("nelder_mead", "ga", "pso") for k in CRITERIA]
    return _out(paired([_j(tables, SINGLE[t, "pid"])[k] for t, k in keys],
                       [_j(tables, SINGLE[t, "pd"])[k] for t, k in keys],
                       [f"{t} {k}" for t, k in keys], "Tables 2.3.1-2.3.4, 2.7.1-2.7.2"))


def _iste_min(tables, tids):
    flags, parts = [], []
    for tid in tids:
        least, text = iste_least({k.lower(): v for k, v in _j(tables, tid).items()})
        flags.append(least)
        if not least:
            parts.append(f"fails {tid}: {text}")
    return dict(verdict=count_verdict(flags), evidence=f"{sum(flags)} of {len(flags)} tables"
                + "".join(f"; {p}" for p in parts))


def iste_minimum_ch2(tables):
    return _iste_min(tables, list(SINGLE.values()) + ["2.3.5", "2.3.6", "2.3.7", "2.3.8", "2.3.9"])


def iste_minimum_ch3(tables):
    return _iste_min(tables, ["3.4.1", "3.4.2", "3.5.1"])


def _level_j(tables, tid):
    t = tables[tid]
    col = t["columns"].index("J")
    return {float(r["label"]): r["values"][col] for r in t["rows"]}


def bsmc_over_pid(tables):
    pid, bsmc = _level_j(tables, "2.7.3"), _level_j(tables, "2.7.4")
    levels = sorted(set(pid) & set(bsmc))
    return _out(paired([bsmc[p] for p in levels], [pid[p] for p in levels],
                       [f"{p:g} %" for p in levels], "Tables 2.7.3-2.7.4"))


def pid_rejection_decreases(tables):
    # GA, ISTE over 0, 10, ..., 50 % (Tables 2.3.5, 2.3.4, 2.3.6-2.3.9)
    js = [_j(tables, tid)["ISTE"] for tid in ("2.3.5", "2.3.4", "2.3.6", "2.3.7", "2.3.8", "2.3.9")]
    steps = trend_steps(js, rising=True, tie=0.0)
    return dict(verdict=count_verdict(steps), evidence="GA ISTE J at 0..50 %: " + " -> ".join(map(_g, js)))


def bsmc_rejection_improves(tables):
    js = [j for _, j in sorted(_level_j(tables, "2.7.4").items())]
    steps = trend_steps(js, rising=False, tie=0.0)
    return dict(verdict=count_verdict(steps), evidence="BSMC J at 0..50 %: " + " -> ".join(map(_g, js)))


def gauss2mf_least_error(tables):
    flags, parts = [], []
    for tid in ("2.6.1", "3.3.1"):
        t = tables[tid]
        for j, column in enumerate(t["columns"]):
            if "error" not in column.lower():  # 3.3.1 also lists MF counts and epochs
                continue
            best = min(t["rows"], key=lambda r: r["values"][j])["label"]
            flags.append(best == "gauss2mf")
            parts.append(f"{tid} {column}: least {best}")
    return dict(verdict=count_verdict(flags), evidence="; ".join(parts))


def anfis_over_nn(tables):
    from ..stats import friedman

    t = tables["3.5.5"]
    col = {c: t["columns"].index(c) for c in ("J", "J_{NN}", "J_{ANF}")}
    rows = t["rows"]
    out = _out(paired([r["values"][col["J_{ANF}"]] for r in rows], [r["values"][col["J_{NN}"]] for r in rows],
                      [f"{r['label']} %" for r in rows], "Table 3.5.5"))
    f = friedman(*[np.log([r["values"][col[c]] for r in rows]) for c in ("J", "J_{NN}", "J_{ANF}")])
    out["evidence"] += f"; Friedman (PSO, NN, ANFIS by level): p = {f.p:.3g}"
    return out


def _nn_columns(table):
    """(NN column, NNAO column) of a Ch 4-5 table (CRLSMC, NN..., NNAO...)."""
    cols = table["columns"]
    return cols.index(next(c for c in cols if c.startswith("NN") and not c.startswith("NNAO"))), \
        cols.index(next(c for c in cols if c.startswith("NNAO")))


def observer_superior(tables):
    flags, parts = [], []
    for measure in ("mse", "tv"):
        for tid in NN_TABLES[measure]:
            nn, ao = _nn_columns(tables[tid])
            wins = [r["values"][ao] < r["values"][nn] for r in tables[tid]["rows"]]
            flags += wins
            if not all(wins):
                parts.append(f"{tid}: NNAO below NN on {sum(wins)} of {len(wins)} links")
    return dict(verdict=count_verdict(flags), evidence=f"{sum(flags)} of {len(flags)} link "
                "comparisons (MSE and TV tables)" + (f"; {'; '.join(parts)}" if parts else ""))


def below_crlsmc(tables):
    flags = []
    for measure in ("tv", "norm"):
        for tid in NN_TABLES[measure]:
            t = tables[tid]
            crl = t["columns"].index("CRLSMC")
            flags += [v < r["values"][crl] for r in t["rows"]
                      for j, v in enumerate(r["values"]) if j != crl]
    return dict(verdict=count_verdict(flags), evidence=f"{sum(flags)} of {len(flags)} printed TV and "
                "2-norm values below CRLSMC's (the 2-norms by 0.1-11 %)")
