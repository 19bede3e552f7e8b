"""What the stated OTDIRM set-up allows Ch 4-5's printed MSE, TV and 2-norm to be.

Every Ch 4-5 results table (4.5.1, 4.8.2-4.8.4, 4.12.1-4.12.3, 5.5.1-5.13.3) reports, per link,
the MSE of the tracking error (4.59), the total variation of the input (4.95) and its 2-norm
over the 0..30 s run at 1e-4 s (300,001 samples). Three facts of the set-up bound them below,
whatever the law:

- **The initial error.** The MSE is the mean of e_k^2 over the samples and e_0 = q(0) - q_d(0)
  is fixed by the printed initial state, so MSE_i >= e_0i^2 / N. From q(0) = (0.9, 0.1, 0.1)
  against q_d(0) = (0, 1, 1), that is 0.81 / 300,001 = 2.7e-6 on every link.
- **Exact tracking's torque.** A law that tracks (and an MSE of 1e-15 says the error is nil
  after the first instants) applies, once the error is gone, tau = tau*(t) - tau_d(t) with
  tau* = D(q_d) qdd_d + C(q_d, qd_d) qd_d + G(q_d) + F(qd_d) (the inverse dynamics along the
  reference) and tau_d the disturbance it rejects. TV and the 2-norm only grow with the
  interval, so TV(tau) >= TV(tau* - tau_d) and ||tau|| >= ||tau* - tau_d|| on [t_tail, 30] s
  (t_tail = 5 s leaves any transient out).
- **Gravity alone.** The same with tau* = G(q_d) (the quasi-static part), for comparison with
  the printed 2-norms.

The bounds are computed on both readings of the plant (`otdirm`, Lagrangian; `otdirm_published`,
(4.58) as printed), with and without friction and disturbance; a printed value is called
impossible when it is below the least of them (the most lenient reading).
"""

from __future__ import annotations

import itertools

import numpy as np

TABLES = {"4.5.1": "otdirm_ch4_smc", "4.8.2": "otdirm_ch4", "4.8.3": "otdirm_ch4",
          "4.8.4": "otdirm_ch4", "4.12.1": "otdirm_ch4", "4.12.2": "otdirm_ch4",
          "4.12.3": "otdirm_ch4", "5.5.1": "otdirm_ch5", "5.5.2": "otdirm_ch5",
          "5.5.3": "otdirm_ch5", "5.9.1": "otdirm_ch5", "5.9.2": "otdirm_ch5",
          "5.9.3": "otdirm_ch5", "5.13.1": "otdirm_ch5", "5.13.2": "otdirm_ch5",
          "5.13.3": "otdirm_ch5"}
READINGS = [dict(plant=p, friction=f, disturbance=d)
            for p, f, d in itertools.product(("otdirm", "otdirm_published"), (True, False),
                                             (True, False))]


def along_reference(scenario, friction: bool = True):
    """(ts, tau* (N, n), G(q_d) (N, n), tau_d (N, n)) on the scenario's grid: the inverse
    dynamics along the reference (friction included unless `friction=False`), its gravity
    part and the disturbance."""
    import jax

    plant = scenario.plant
    ts = scenario.t0 + scenario.dt * np.arange(scenario.n_steps + 1)
    q, qd, qdd = jax.vmap(scenario.reference)(ts)

    def inverse_dynamics(a, b, c):
        tau = plant.mass_matrix(a) @ c + plant.coriolis(a, b) @ b + plant.gravity(a)
        return tau + plant.friction(b) if friction else tau

    tau = jax.vmap(inverse_dynamics)(q, qd, qdd)
    gravity = jax.vmap(plant.gravity)(q)
    tau_d = jax.vmap(lambda t: scenario.disturbance(t, plant.n_dof))(ts)
    return ts, np.asarray(tau), np.asarray(gravity), np.asarray(tau_d)


def bounds(t1: float = 30.0, dt: float = 1e-4, t_tail: float = 5.0) -> dict:
    """The lower bounds (module doc) per scenario and reading: `mse_floor` per scenario;
    per reading the exact-tracking TV and 2-norm on [t_tail, t1], and gravity's over [0, t1]."""
    from .. import metrics, scenarios

    out = {"t1": t1, "dt": dt, "t_tail": t_tail, "mse_floor": {}, "readings": []}
    for name in sorted(set(TABLES.values())):
        scn = scenarios.make(name, t1=t1, dt=dt)
        e0 = np.asarray(scn.q0) - np.asarray(scn.reference(scn.t0)[0])
        n_samples = scn.n_steps + 1
        out["mse_floor"][name] = dict(e0=e0.tolist(), samples=n_samples,
                                      floor=(e0 ** 2 / n_samples).tolist())
    for reading in READINGS:
        scn = scenarios.make("otdirm_ch4", t1=t1, dt=dt, plant=reading["plant"],
                             **({} if reading["disturbance"] else {"disturbance": None}))
        ts, tau, gravity, tau_d = along_reference(scn, friction=reading["friction"])
        applied = (tau - tau_d)[ts >= t_tail - 1e-12]
        out["readings"].append(dict(reading, samples=len(ts),
                                    tv_tail=np.asarray(metrics.total_variation(ts, applied)).tolist(),
                                    norm_tail=np.asarray(metrics.input_2norm(ts, applied)).tolist(),
                                    gravity_tv=np.asarray(metrics.total_variation(ts, gravity)).tolist(),
                                    gravity_norm=np.asarray(metrics.input_2norm(ts, gravity)).tolist()))
    return out


def _label(reading):
    return (reading["plant"] + ("" if reading["friction"] else ", no friction")
            + ("" if reading["disturbance"] else ", no disturbance"))


def judge(result: dict, tables: dict) -> list[dict]:
    """One row per printed value of the Ch 4-5 tables: the measure, the least bound over the
    readings, whether the printed value is below it (`impossible`) and the readings whose bound
    it meets (`possible_under`; every reading for the MSE, whose floor is the initial error's);
    the 2-norms also with their ratio to the printed model's (4.58) gravity 2-norm."""
    readings = result["readings"]
    published = next(r for r in readings if r["plant"] == "otdirm_published"
                     and r["friction"] and r["disturbance"])
    rows = []
    for tid, scenario in TABLES.items():
        table = tables[tid]
        title = table["title"].lower()
        measure = "mse" if "mse" in title else "tv" if "total" in title else "norm"
        floor = np.asarray(result["mse_floor"][scenario]["floor"])
        per_reading = [floor] * len(readings) if measure == "mse" else [
            np.asarray(r[f"{measure}_tail"]) for r in readings]
        for link, row in enumerate(table["rows"]):
            for column, value in zip(table["columns"], row["values"]):
                bound = min(float(b[link]) for b in per_reading)
                entry = dict(table=tid, scenario=scenario, measure=measure, link=link + 1,
                             law=column, printed=float(value), bound=bound,
                             impossible=bool(value < bound),
                             possible_under=[_label(r) for r, b in zip(readings, per_reading)
                                             if value >= b[link]])
                if measure == "norm":
                    entry["gravity_norm_ratio"] = float(value / published["gravity_norm"][link])
                rows.append(entry)
    return rows


def run(mode, out):
    """The `bounds.printed` item: the bounds on the thesis's grid (whatever the mode: they
    cost no rollout) and every printed Ch 4-5 value judged against them."""
    from .tables import tables
    from .items import jsonable

    result = bounds()
    return jsonable(dict(result, rows=judge(result, tables())))


def format_result(result, mode) -> str:
    rows = result["rows"]
    lines = [f"Lower bounds from the stated set-up on the thesis's grid (0..{result['t1']:g} s at "
             f"{result['dt']:g} s, {result['readings'][0]['samples']} samples; the TV and 2-norm "
             f"of exact tracking on [{result['t_tail']:g}, {result['t1']:g}] s, the least over "
             "the readings: `otdirm` / `otdirm_published`, with and without friction and the "
             "disturbance).", "",
             "| reading | TV bound per link | 2-norm bound per link | gravity TV | gravity 2-norm |",
             "|---|---|---|---|---|"]
    for r in result["readings"]:
        lines.append(f"| {_label(r)} | " + " | ".join(
            ", ".join(f"{v:.4g}" for v in r[k])
            for k in ("tv_tail", "norm_tail", "gravity_tv", "gravity_norm")) + " |")
    lines += ["", "| measure | printed values | below the least bound (impossible) | "
              "printed range | least bound per link |", "|---|---|---|---|---|"]
    for measure, name in (("mse", "MSE"), ("tv", "TV"), ("norm", "2-norm")):
        sel = [r for r in rows if r["measure"] == measure]
        bound_by_link = {}
        for r in sel:
            bound_by_link.setdefault(r["link"], set()).add(f"{r['bound']:.3g}")
        lines.append(f"| {name} | {len(sel)} | {sum(r['impossible'] for r in sel)} | "
                     f"{min(r['printed'] for r in sel):.3g} .. {max(r['printed'] for r in sel):.3g} | "
                     + "; ".join(f"link {k}: {'/'.join(sorted(v))}" for k, v in bound_by_link.items())
                     + " |")
    ratios = [r["gravity_norm_ratio"] for r in rows if r["measure"] == "norm" and r["law"] != "CRLSMC"]
    lines += ["", f"The printed 2-norms of the NN laws are {min(ratios):.3f} to {max(ratios):.3f} "
              "times the 2-norm of (4.58)'s gravity torque along q_d."]
    for measure, name in (("mse", "MSE"), ("tv", "TV"), ("norm", "2-norm")):
        sel = [set(r["possible_under"]) for r in rows if r["measure"] == measure]
        every = sorted(set.intersection(*sel)) if sel else []
        lines.append(f"- Readings under which every printed {name} is possible: "
                     + (", ".join(every) if every else "none") + ".")
    return "\n".join(lines)


def item():
    from .items import Item

    return Item("bounds.printed", 4, "the printed Ch 4-5 MSE, TV and 2-norm against what the "
                "stated set-up allows (lower bounds)", (), run, format_result, (5.0, 10.0))
