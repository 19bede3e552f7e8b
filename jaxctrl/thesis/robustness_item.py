"""The `robustness.adaptive` item: the thesis's robustness claims for its adaptive laws
("ANFIS adaptive BSMC controller is robust while considering the uncertainties in the system
parameters and disturbances in the input torque", §2.8; the ANFIS-APIDSMCB's "considerable
robustness to parameter variation and external disturbance", abstract and §3.1).

Each law keeps its nominal model while the plant it drives is drawn with every physical
parameter multiplied by U[0.9, 1.1] (`perturb_parameters`, the thesis's "10 % uncertainty"),
at each disturbance level; all draws and levels run as one vmapped batch per law. Beside each
adaptive law, its fixed-gain base law (BSMC, PIDSMCB) under the same draws. Measured: the tail
RMS tracking error (the last 20 % of the run), worst joint; the claim's rule: below 1e-2 rad in
every draw and level.
"""

from __future__ import annotations

import numpy as np

from .items import Item, jsonable

LAWS = (("absmc", "bsmc", "single_link_ch2", (0.0, 10.0, 50.0)),
        ("anfis_apidsmcb", "pidsmcb", "two_link_ch3", (5.0, 10.0)))
TAIL_LIMIT = 1e-2  # rad
UNCERTAINTY = 0.1


def tail_errors(controller: str, scenario: str, levels, n_draws: int, t1: float, seed: int = 0):
    """(levels x draws) worst-joint tail RMS errors of `controller` (nominal model) on
    perturbed plants; NaN where a rollout failed."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    from .. import controllers, metrics, scenarios
    from ..disturbances import perturb_parameters
    from ..simulate import simulate

    keys = jax.random.split(jax.random.key(seed), n_draws)
    batch = []
    for level in levels:
        scn = scenarios.make(scenario, t1=t1, disturbance_percent=level)
        for k in keys:
            batch.append(eqx.tree_at(lambda s: s.plant, scn, perturb_parameters(scn.plant, k, UNCERTAINTY)))
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *batch)
    ctrl = controllers.make(controller, scenarios.make(scenario).plant)

    def one(s):
        traj = simulate(s, ctrl, save_every=10)
        rms = jnp.max(metrics.tail_rms(traj.ts, traj.error))
        return jnp.where(traj.status == 0, rms, jnp.nan)

    out = np.asarray(jax.jit(jax.vmap(one))(stacked))
    return out.reshape(len(levels), n_draws)


def run(mode, out):
    n_draws = 8 if mode.name != "full" else 32
    rows = []
    for adaptive, base, scenario, levels in LAWS:
        for law in (adaptive, base):
            errors = tail_errors(law, scenario, levels, n_draws, mode.figure_t1)
            for level, per_draw in zip(levels, errors):
                rows.append(dict(law=law, adaptive=law == adaptive, scenario=scenario,
                                 level=level, draws=n_draws, tail_rms=per_draw,
                                 worst=float(np.nanmax(per_draw)) if np.isfinite(per_draw).any()
                                 else float("nan"),
                                 failed=int(np.sum(~np.isfinite(per_draw)))))
    return jsonable({"rows": rows, "t1": mode.figure_t1, "uncertainty": UNCERTAINTY})


def format_result(result, mode) -> str:
    lines = [f"Each law's nominal model against plants with every parameter x U[0.9, 1.1], "
             f"{result['rows'][0]['draws']} draws per level, 0..{result['t1']:g} s; the worst "
             f"joint's tail RMS error (last 20 %); the claim needs it below {TAIL_LIMIT:g} rad "
             "everywhere.", "",
             "| law | scenario | level % | median tail RMS [rad] | worst [rad] | failed rollouts |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        med = np.nanmedian(r["tail_rms"]) if np.isfinite(r["tail_rms"]).any() else float("nan")
        lines.append(f"| {r['law']}{' (adaptive)' if r['adaptive'] else ''} | {r['scenario']} | "
                     f"{r['level']:g} | {med:.3g} | {r['worst']:.3g} | {r['failed']} |")
    return "\n".join(lines)


ROBUSTNESS = Item("robustness.adaptive", 3, "the adaptive laws' robustness to parameter "
                  "variation and disturbance (ABSMC, ANFIS-APIDSMCB)", (), run, format_result,
                  (10.0, 20.0))
