"""The thesis's claims, each with a verdict (holds / partly holds / does not hold / not
testable) and its evidence, from the results of a `jaxctrl reproduce` run."""

from __future__ import annotations

import math

import numpy as np

BEGIN, END = "<!-- claims:begin -->", "<!-- claims:end -->"


def _verdict(flags):
    flags = [bool(f) for f in flags]
    if not flags:
        return None
    if all(flags):
        return "holds"
    return "partly holds" if any(flags) else "does not hold"


def _judged(claim, thesis, flags, parts, item, limit=None):
    """The claim row from per-case flags and evidence, or None if no case was found."""
    verdict = _verdict(flags)
    if verdict is None:
        return None
    shown = parts if limit is None else parts[:limit] + (["..."] if len(parts) > limit else [])
    return dict(claim=claim, thesis=thesis, verdict=verdict, evidence="; ".join(shown), item=item)


def _g(x):
    return f"{x:.3g}" if isinstance(x, (int, float)) and math.isfinite(x) else str(x)


def _orderings(results):
    out = []
    for rid, res in results.items():
        if rid.startswith("study."):
            out += res.get("orderings", [])
    return out


def _ordering_claim(results, text, thesis, pattern):
    found = [o for o in _orderings(results) if pattern in o["claim"]]
    verdict = _verdict(o["holds"] for o in found)
    if verdict is None:
        return None
    held = sum(o["holds"] for o in found)
    failing = [o["claim"] for o in found if not o["holds"]][:3]
    evidence = f"{held} of {len(found)} tunings" + (f"; fails: {'; '.join(failing)}" if failing else "")
    return dict(claim=text, thesis=thesis, verdict=verdict, evidence=evidence, item="study.*")


def _disturbance_claim(results):
    flags, parts = [], []
    bsmc = [o for o in _orderings(results) if "grows with the disturbance" in o["claim"]]
    for o in bsmc:
        flags.append(o["holds"])
        parts.append("BSMC " + " < ".join(_g(v) for v in o["detail"]))
    for rid in ("study.two_link_smc", "study.three_link_smc"):
        rows = results.get(rid, {}).get("rows", [])
        for ctrl in ("smc", "smcb", "pidsmcb"):
            js = [(10.0 if r["percent"] is None else r["percent"], r["best_cost"])
                  for r in rows if r["controller"] == ctrl]
            if len(js) == 3:
                costs = [j for _, j in sorted(js)]
                flags.append(all(a <= b for a, b in zip(costs, costs[1:])))
                parts.append(f"{rid[6:]} {ctrl} at 5/7.5/10 %: " + ", ".join(_g(c) for c in costs))
    return _judged("J rises with the disturbance level", "Tables 2.7.3-2.7.4, 3.4.3-3.4.5",
                   flags, parts, "study.*")


def _compare_entries(results):
    for rid, res in results.items():
        if rid.startswith("compare."):
            yield rid, res["comparison"]["controllers"]


def _nn_effort_at_defaults(results):
    flags, parts = [], []
    for rid, entries in _compare_entries(results):
        names = list(entries)
        base = [n for n in names if not n.startswith("nn")]
        nn = [n for n in names if n.startswith("nn") and not n.startswith("nnao")]
        for b in base:
            for v in nn:
                tv_b, tv_v = sum(entries[b]["tv"]), sum(entries[v]["tv"])
                n2_b, n2_v = sum(entries[b]["norm2"]), sum(entries[v]["norm2"])
                flags.append(tv_v < tv_b and n2_v < n2_b)
                parts.append(f"{v}/{b}: TV x{tv_v / tv_b:.2g}, 2-norm x{n2_v / n2_b:.2g}")
    return _judged("the NN variants reduce chattering (TV) and control effort (2-norm), default gains",
                   "§4.8, 4.12, 5.5, 5.9, 5.13", flags, parts, "compare.*")


def _nn_effort_tuned(results):
    rows = results.get("chattering", {}).get("rows", [])
    flags, parts = [], []
    for (pair, w) in sorted({(r["pair"], r["weight"]) for r in rows}):
        group = {r["controller"]: r for r in rows if r["pair"] == pair and r["weight"] == w}
        base, nn = group.get(pair), group.get("nn" + pair)
        if base and nn:
            flags.append(nn["J"] <= base["J"] and nn["tv"] <= base["tv"])
            parts.append(f"{pair} w={w:g}: J {_g(nn['J'])} vs {_g(base['J'])}, TV {_g(nn['tv'])} "
                         f"vs {_g(base['tv'])}, ISTE {_g(nn['iste'])} vs {_g(base['iste'])}")
    return _judged("the NN variants reduce chattering: both laws tuned (same PSO budget) on "
                   "ISTE + w TV", "§4.8, 5.5 (the chattering claim, tested fairly)", flags,
                   parts, "chattering")


def _observer_tracks(results):
    flags, parts = [], []
    for rid, entries in _compare_entries(results):
        for name in entries:
            if name.startswith("nnao") and "nn" + name[4:] in entries:
                full, obs = entries["nn" + name[4:]], entries[name]
                ratio = max(o / max(f, 1e-300) for o, f in zip(obs["mse"], full["mse"]))
                flags.append(ratio <= 3.0)
                parts.append(f"{name}/{'nn' + name[4:]}: MSE x{ratio:.2g}")
    return _judged("the observer-based variants track like the full-state ones (MSE within x3)",
                   "Tables 4.5.1, 4.8.2, 4.12.1, 5.5.1, 5.9.1, 5.13.1", flags, parts, "compare.*")


def _mse_magnitudes(results):
    parts, flags = [], []
    for rid, entries in _compare_entries(results):
        for name, e in entries.items():
            thesis = e.get("thesis", {}).get("mse")
            if thesis:
                ours = e.get("mse_hat", e["mse"])
                ratio = max(o / max(t, 1e-300) for o, t in zip(ours, thesis["values"]))
                flags.append(ratio < 10.0)
                parts.append(f"{name}: x{ratio:.1e} the printed (Table {thesis['table']})")
    return _judged("the MSE magnitudes of Chs 4-5 (1e-15 to 1e-22), within x10",
                   "Tables 4.x.1, 5.x.1", flags, parts, "compare.*", limit=6)


def _reaching(results):
    rows = [r for r in results.get("reaching_times", {}).get("rows", []) if r.get("measured")]
    flags, parts = [], []
    for r in rows:
        flags.append(0.5 <= r["measured"] / r["formula"] <= 2.0 if r["formula"] > 0 else False)
        parts.append(f"{r['controller']} joint {r['joint']}: {_g(r['measured'])} s vs {_g(r['formula'])} s")
    return _judged("the terminal laws reach e = 0 in the time (5.18) / (5.77) / (5.135) gives "
                   "(within x2)", "(5.18), (5.77), (5.135)", flags, parts, "reaching_times")


def _scheduling(results):
    rows = results.get("study.scheduling", {}).get("rows", [])
    out = []
    training = [r for r in rows if r["kind"] == "training"]
    if training:
        flags, parts = [], []
        for (table, ds) in sorted({(r["table"], r["data_set"]) for r in training}):
            group = [r for r in training if r["table"] == table and r["data_set"] == ds]
            for gain in group[0]["rmse"]:
                best = min(group, key=lambda r: r["rmse"][gain])["mf"]
                flags.append(best == "gauss2mf")
                parts.append(f"Table {table} {gain}: least {best}")
        out.append(dict(claim="gauss2mf gives the least ANFIS training error",
                        thesis="Tables 2.6.1, 3.3.1", verdict=_verdict(flags),
                        evidence="; ".join(parts), item="study.scheduling"))
    comparison = [r for r in rows if r["kind"] == "comparison"]
    if comparison:
        ratios = [r["J_ANFIS"] / r["J_pso"] for r in comparison]
        out.append(dict(claim="the ANFIS-scheduled J is close to PSO's (within x10)",
                        thesis="Tables 3.4.6, 3.5.5",
                        verdict=_verdict(0.1 <= x <= 10 for x in ratios),
                        evidence="J_ANFIS / J_PSO: " + ", ".join(f"{x:.2g}" for x in ratios),
                        item="study.scheduling"))
        from ..stats import anova1

        flags, parts = [], []
        for table in sorted({r["table"] for r in comparison}):
            group = [r for r in comparison if r["table"] == table]
            a = anova1(*[np.asarray([r[k] for r in group]) for k in ("J_pso", "J_NN", "J_ANFIS")])
            flags.append(a.p > 0.05)
            parts.append(f"Table {table}: F = {a.F:.2f}, p = {a.p:.2f}")
        out.append(dict(claim="no significant difference between PSO, NN and ANFIS (one-way "
                              "ANOVA, 5 %)", thesis="Fig 3.15", verdict=_verdict(flags),
                        evidence="; ".join(parts), item="study.scheduling"))
    return out


def _lab(results):
    rows = results.get("lab_arm", {}).get("rows", [])
    if not rows:
        return None
    by = {(r["gains"], r["effect"]): r for r in rows}
    cont = by.get(("default", "continuous (the model alone)"))
    quant = by.get(("default", "0.2 deg encoder quantisation"))
    evidence = (f"simulated here {', '.join(_g(v) for v in cont['mse'])} continuous; with 0.2 deg "
                f"quantisation alone {', '.join(_g(v) for v in quant['mse'])} (experiment: 1.2e-4, "
                "1.4e-3)") if cont and quant else "-"
    return dict(claim="the experimental MSE on the lab arm (1.2e-4, 1.4e-3) against the simulated "
                      "(1.6e-8, 6.9e-9)", thesis="§4.8.2", verdict="not testable",
                evidence="no rig here; " + evidence, item="lab_arm")


def claims(results: dict) -> list[dict]:
    """Every claim the results can judge, in the thesis's order."""
    found = [
        _ordering_claim(results, "ISTE gives the smallest J, then ISE, then IATE",
                        "§2.3, Tables 2.3.1-2.3.9, 3.4.1-3.4.2", "J(ISTE) < J(ISE) < J(IATE)"),
        _ordering_claim(results, "GA and PSO reach a J <= Nelder-Mead's (fminsearch)",
                        "Tables 2.3.1-2.3.4", "GA and PSO <= Nelder-Mead"),
        _ordering_claim(results, "PID reaches a J <= PD's", "Tables 2.3.1-2.3.4, 2.7.1-2.7.2",
                        "PID <= PD"),
        _ordering_claim(results, "PIDSMCB reaches a J <= PID's", "Tables 3.4.2, 3.4.5",
                        "PIDSMCB <= PID"),
        _ordering_claim(results, "PIDSMCB <= SMCB <= SMC in J", "Tables 3.4.3-3.4.5",
                        "PIDSMCB <= SMCB <= SMC"),
        _disturbance_claim(results), _nn_effort_at_defaults(results), _nn_effort_tuned(results),
        _observer_tracks(results), _mse_magnitudes(results), _reaching(results),
        *_scheduling(results), _lab(results),
    ]
    return [c for c in found if c is not None and c["verdict"] is not None]


def format_claims(rows, command: str) -> str:
    if not rows:
        return f"`{command}`: these items judge none of the thesis's claims."
    lines = [f"Generated by `{command}` (see its report.md for every number).", "",
             "| # | the thesis claims | where | verdict | evidence |", "|---|---|---|---|---|"]
    for i, c in enumerate(rows, 1):
        lines.append(f"| {i} | {c['claim']} | {c['thesis']} | **{c['verdict']}** | "
                     f"{c['evidence'].replace('|', '/')} |")
    return "\n".join(lines)


def update_reproduction(path, text: str):
    """Write `text` between the claims markers of REPRODUCTION.md (appended if absent)."""
    from pathlib import Path

    path = Path(path)
    doc = path.read_text() if path.is_file() else ""
    block = f"{BEGIN}\n{text}\n{END}"
    if BEGIN in doc and END in doc:
        doc = doc[:doc.index(BEGIN)] + block + doc[doc.index(END) + len(END):]
    else:
        doc = doc.rstrip() + "\n\n## The thesis's claims, tested\n\n" + block + "\n"
    path.write_text(doc)
