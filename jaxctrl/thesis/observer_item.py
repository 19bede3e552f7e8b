"""The `observer.convergence` item: the RBFNN adaptive observer's estimation errors q~ = q -
q_hat and p~ = qd - p_hat over time for the six observer-based laws on their scenarios
(Theorem 4.2, (4.92)-(4.93): q~ -> 0, p~ -> 0), as settling times, tail RMS and a figure."""

from __future__ import annotations

import numpy as np

from . import figures
from .experiments import OBSERVER_LAWS, _rollout
from .items import Item, _fig, _figure_lines, jsonable

TOL_Q, TOL_P = 1e-3, 1e-2  # rad, rad/s: the settling bands


def run(mode, out):
    from .. import metrics

    rows, errors = [], {}
    for law, scenario in OBSERVER_LAWS.items():
        _, traj = _rollout(scenario, law, mode.printed_t1, save_every=10)
        ts = np.asarray(traj.ts)
        q_t, p_t = (np.asarray(traj.outputs[k]) for k in ("q_tilde", "p_tilde"))
        ok = int(traj.status) == 0 and np.all(np.isfinite(q_t)) and np.all(np.isfinite(p_t))
        conv = metrics.observer_convergence(ts, q_t, p_t, TOL_Q, TOL_P) if ok else None
        rows.append(dict(law=law, scenario=scenario, status=int(traj.status),
                         q_tilde0=np.abs(q_t[0]), p_tilde0=np.abs(p_t[0]),
                         t_q=None if conv is None else conv["t_q"],
                         t_p=None if conv is None else conv["t_p"],
                         tail_rms_q=metrics.tail_rms(ts, q_t), tail_rms_p=metrics.tail_rms(ts, p_t),
                         converged=bool(ok and np.all(np.isfinite(conv["t_q"]))
                                        and np.all(np.isfinite(conv["t_p"])))))
        if ok:
            errors[law] = (ts, q_t, p_t)
    path = _fig(out, "observer_convergence")
    figures.observer_errors(errors, out / path, "observer estimation errors, (4.92)-(4.93)")
    return jsonable({"rows": rows, "figures": [path], "t1": mode.printed_t1})


def format_result(result, mode) -> str:
    fmt = lambda v: "-" if v is None else ", ".join(f"{x:.2g}" for x in v)  # noqa: E731
    lines = [f"Default gains over 0..{result['t1']:g} s; settled: |q~| <= {TOL_Q:g} rad and "
             f"|p~| <= {TOL_P:g} rad/s from then on; tail: the last 20 %.", "",
             "| law | scenario | abs p~(0) | q~ settles at [s] | p~ settles at [s] | tail RMS q~ | "
             "tail RMS p~ | converged |", "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['law']} | {r['scenario']} | {fmt(r['p_tilde0'])} | {fmt(r['t_q'])} | "
                     f"{fmt(r['t_p'])} | {fmt(r['tail_rms_q'])} | {fmt(r['tail_rms_p'])} | "
                     f"{'yes' if r['converged'] else 'no'} |")
    return "\n".join([*lines, "", *_figure_lines(result)])


OBSERVER_CONVERGENCE = Item("observer.convergence", 4, "the NN observer's estimation errors "
                            "q~ and p~ over time, (4.92)-(4.93)", (), run, format_result,
                            (19.0, 50.0), figure_labels=(figures.EXTRA,))
