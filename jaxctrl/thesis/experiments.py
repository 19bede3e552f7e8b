"""The `reproduce` items that test claims rather than regenerate a table: the printed
observer-based laws, the terminal laws' reaching times, the chattering claim tuned fairly, the
laboratory arm, and the input-data Table 4.8.1."""

from __future__ import annotations

import numpy as np

from . import figures
from .items import Item, _fig, _figure_lines, _save_traces, jsonable
from .tables import tables as thesis_tables

OBSERVER_LAWS = {"nnaosmc": "otdirm_ch4_smc", "nnaobsmc": "otdirm_ch4", "nnaoibsmc": "otdirm_ch4",
                 "nnaotsmc": "otdirm_ch5", "nnaobtsmc": "otdirm_ch5", "nnaoibtsmc": "otdirm_ch5"}


def _rollout(scenario, name, t1, dt=None, save_every=1, scenario_overrides=None, **kwargs):
    from .. import controllers, scenarios
    from ..simulate import simulate

    over = {"t1": t1} if dt is None else {"t1": t1, "dt": dt}
    scn = scenarios.make(scenario, **over, **(scenario_overrides or {}))
    return scn, simulate(scn, controllers.make(name, scn.plant, **kwargs), save_every=save_every)


def _measures(traj):
    from .. import metrics

    ok = int(traj.status) == 0
    nan = [float("nan")] * traj.q.shape[1]
    return dict(status=int(traj.status),
                mse=np.asarray(metrics.mse(traj.ts, traj.error)).tolist() if ok else nan,
                tv=np.asarray(metrics.total_variation(traj.ts, traj.tau)).tolist() if ok else nan)


# --- the printed observer-based laws (4.43), (4.80), (4.149), (5.38), (5.97), (5.154) ----------
def _printed_run(mode, out):
    rows = []
    for name, scenario in OBSERVER_LAWS.items():
        for form in ("jaxctrl", "printed"):
            _, traj = _rollout(scenario, name, mode.printed_t1, dt=2e-5, save_every=5,
                               law_form=form)
            rows.append(dict(controller=name, scenario=scenario, law_form=form, **_measures(traj)))
    return jsonable({"rows": rows})


def _printed_format(result, mode):
    lines = [f"0..{mode.printed_t1:g} s, RK4 at 2e-5 s sampled at 1e-4 s; `law_form=\"printed\"`: "
             "tau = Lambda3 s_hat + K tanh(s_hat/phi) + W^T sigma(X_hat), s_hat = s/phi, X_hat "
             "from p_hat; `jaxctrl`: k1 s + K tanh(s/phi) + W^T sigma(X_hat), X_hat from q_hat_dot.",
             "", "| controller | scenario | law | status | MSE per link | TV per link |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        mse = ", ".join(f"{v:.3g}" for v in r["mse"])
        tv = ", ".join(f"{v:.4g}" for v in r["tv"])
        lines.append(f"| {r['controller']} | {r['scenario']} | {r['law_form']} | {r['status']} | "
                     f"{mse} | {tv} |")
    return "\n".join(lines)


PRINTED_LAWS = Item("printed_laws", 4, "the printed observer-based laws against jaxctrl's",
                    (), _printed_run, _printed_format, (35.0, 150.0))


# --- the terminal laws' reaching times against (5.18), (5.77), (5.135) -------------------------
def _reaching_run(mode, out):
    import jax.numpy as jnp

    from .. import controllers, metrics

    rows = []
    for name in ("tsmc", "btsmc", "ibtsmc"):
        scn, traj = _rollout("otdirm_ch5", name, mode.reaching_t1, save_every=10,
                             scenario_overrides=dict(disturbance=None))
        g = controllers.defaults(name, scn.plant)
        ts, s, e = np.asarray(traj.ts), np.asarray(traj.outputs["s"]), np.asarray(traj.error)
        t_r = np.asarray(metrics.reaching_time(ts, s, float(np.max(g["phi"]))))
        for j in range(e.shape[1]):
            if not np.isfinite(t_r[j]):
                rows.append(dict(controller=name, joint=j + 1, t_r=None))
                continue
            k = int(np.searchsorted(ts, t_r[j]))
            e_r = abs(float(e[k, j]))
            band = max(1e-4, 1e-2 * e_r)
            t_e = float(metrics.reaching_time(ts[k:], e[k:, j], band))
            if name == "tsmc":
                formula = metrics.tsmc_reaching_time(e_r, g["lam"], g["omega1"], g["omega2"])
                alt = metrics.nonsingular_tsm_reaching_time(e_r, g["lam"], g["omega1"], g["omega2"])
            elif name == "btsmc":
                formula = metrics.btsmc_reaching_time(e_r, g["lam1"], g["lam2"], g["omega1"], g["omega2"])
                alt = None
            else:
                formula = metrics.ibtsmc_reaching_time(e_r, g["lam1"], g["lam2"], g["lam3"],
                                                       g["omega1"], g["omega2"])
                alt = None
            rows.append(dict(controller=name, joint=j + 1, t_r=float(t_r[j]), e_r=e_r,
                             measured=t_e - float(t_r[j]) if np.isfinite(t_e) else None,
                             formula=float(jnp.asarray(formula)),
                             nonsingular=None if alt is None else float(jnp.asarray(alt))))
    return jsonable({"rows": rows})


def _reaching_format(result, mode):
    lines = ["On `otdirm_ch5` without disturbance, default gains: t_r = when |s| <= phi for good; "
             "the sliding phase ends when |e| <= max(1e-4, 1e-2 |e(t_r)|). Formula: (5.18) / "
             "(5.77) / (5.135) as printed at e(t_r) (TSMC also Feng et al.'s nonsingular form, "
             "the surface jaxctrl uses by default).", "",
             "| law | joint | t_r [s] | abs e(t_r) | sliding time measured [s] | formula [s] | "
             "nonsingular form [s] |", "|---|---|---|---|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.3g}"  # noqa: E731
    for r in result["rows"]:
        lines.append(f"| {r['controller']} | {r['joint']} | {fmt(r.get('t_r'))} | {fmt(r.get('e_r'))} | "
                     f"{fmt(r.get('measured'))} | {fmt(r.get('formula'))} | {fmt(r.get('nonsingular'))} |")
    return "\n".join(lines)


REACHING = Item("reaching_times", 5, "reaching times of the terminal laws against (5.18), "
                "(5.77), (5.135)", (), _reaching_run, _reaching_format, (11.0, 20.0))


# --- "NN variants reduce chattering and effort", tested fairly ---------------------------------
CHATTER_PAIRS = (("bsmc", "nnbsmc", "otdirm_ch4"), ("tsmc", "nntsmc", "otdirm_ch5"))


def _chatter_run(mode, out):
    import jax
    import jax.numpy as jnp

    from .. import controllers, metrics, scenarios, tune
    from ..simulate import simulate

    pairs = CHATTER_PAIRS[:1] if mode.name == "quick" else CHATTER_PAIRS
    rows = []
    for base, nn, scenario in pairs:
        scn = scenarios.make(scenario, t1=mode.chatter_t1)
        ref = simulate(scn, controllers.make(base, scn.plant), save_every=10)
        iste_ref = float(jnp.sum(metrics.iste(ref.ts, ref.error)))
        tv_ref = float(jnp.sum(metrics.total_variation(ref.ts, ref.tau)))
        for w in mode.chatter_weights:
            def cost(traj, w=w):
                return (jnp.sum(metrics.iste(traj.ts, traj.error)) / iste_ref
                        + w * jnp.sum(metrics.total_variation(traj.ts, traj.tau)) / tv_ref)

            for name in (base, nn):
                params = [g for g in controllers.gain_names(name) if g not in ("omega1", "omega2")]
                obj = tune.objective(scn, name, params, cost=cost)
                res = tune.run(tune.PSO(n_particles=mode.chatter_particles), obj,
                               jax.random.key(0), mode.chatter_iters, progress=False,
                               step_check=False)
                best = simulate(scn, obj.controller_for(jnp.asarray(res.best_theta)), save_every=10)
                rows.append(dict(pair=base, scenario=scenario, weight=w, controller=name,
                                 J=res.best_cost,
                                 iste=float(jnp.sum(metrics.iste(best.ts, best.error))),
                                 tv=float(jnp.sum(metrics.total_variation(best.ts, best.tau))),
                                 norm2=float(jnp.sum(metrics.input_2norm(best.ts, best.tau))),
                                 evaluations=res.n_evals))
    return jsonable({"rows": rows})


def _chatter_format(result, mode):
    lines = ["Each law tuned by the same PSO (same budget and seed, its own gains in [x/10, 10x] "
             "around its defaults) on J_w = ISTE / ISTE_0 + w TV / TV_0 (ISTE_0, TV_0: the "
             "model-based law at its default gains).", "",
             "| pair | weight w | controller | best J_w | ISTE | TV(tau) | 2-norm(tau) |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['pair']} | {r['weight']:g} | {r['controller']} | {r['J']:.4g} | "
                     f"{r['iste']:.3g} | {r['tv']:.4g} | {r['norm2']:.4g} |")
    return "\n".join(lines)


CHATTERING = Item("chattering", 4, "the NN variants' chattering and effort, tuned on the same "
                  "multi-objective cost", (), _chatter_run, _chatter_format, (25.0, 360.0))


# --- §4.8.2: the laboratory arm --------------------------------------------------------------
def _lab_run(mode, out):
    from .. import controllers, scenarios
    from ..simulate import simulate
    from .lab import EFFECTS, lab_experiment

    rows = lab_experiment(t1=mode.lab_t1)
    traces = {}
    for label in ("continuous (the model alone)", "0.2 deg encoder quantisation",
                  "10 RPM servo speed limit", "all four + 10 RPM"):
        scn = scenarios.make("two_link_lab", t1=min(mode.lab_t1, 10.0), **EFFECTS[label])
        traces[label] = figures.Trace.of(simulate(scn, controllers.make("bsmc", scn.plant)))
    _save_traces(out, "lab", traces)
    path = _fig(out, "lab_arm")
    figures.overlay(traces, out / path, "BSMC on the laboratory arm: digital effects and the 10 RPM servo limit")
    return jsonable({"rows": rows, "figures": [path]})


def _lab_format(result, mode):
    from .lab import format_lab

    return "\n".join([f"BSMC and NNAOBSMC on `two_link_lab` over 0..{mode.lab_t1:g} s.", "",
                      format_lab(result["rows"]), "", *_figure_lines(result)])


LAB = Item("lab_arm", 4, "§4.8.2: the laboratory arm with a digital implementation", (),
           _lab_run, _lab_format, (29.0, 50.0), figure_labels=("Figs 4.32-4.36",))


# --- input data: Table 4.8.1 -----------------------------------------------------------------
def _input_run(mode, out):
    from .. import plants

    otdirm = plants.make("otdirm")
    rows = []
    for row in thesis_tables()["4.8.1"]["rows"]:
        field = row["label"].replace("_", "")
        ours = getattr(otdirm, field, None)
        rows.append(dict(symbol=row["label"], definition=row["values"][0], printed=row["values"][1],
                         jaxctrl=None if ours is None else float(np.asarray(ours))))
    return {"rows": rows}


def _input_format(result, mode):
    lines = ["Input data (not a result): the OTDIRM's parameters as printed and as `plants.make("
             "\"otdirm\")` uses them.", "", "| symbol | definition | printed | jaxctrl |",
             "|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['symbol']} | {r['definition']} | {r['printed']} | {r['jaxctrl']} |")
    return "\n".join(lines)


INPUT_4_8_1 = Item("input.4.8.1", 4, "Table 4.8.1: the OTDIRM's physical parameters (input data)",
                   ("4.8.1",), _input_run, _input_format, (1.0, 1.0), input_tables=("4.8.1",))
