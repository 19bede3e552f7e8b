"""The `weights.offline` item: the abstract's "the weights of both NN observer and NN
approximator are adjusted off-line using PSO", tried.

For three observer-based laws (NNAOSMC, NNAOBSMC, NNAOTSMC, on their Ch 4-5 scenarios), PSO
tunes the initial weights W(0) of the approximator (4.8) and W_o(0) of the observer (4.24),
both (7 neurons x 3 joints), 42 values in [-BOUND, BOUND], on ISTE over a training horizon, from
random starts, one seed per run (`tune.run_repeats`, every seed in one vmapped batch). The
on-line laws (4.10), (4.30) then go on adapting from there, as the thesis's do. Each seed's
pre-trained weights and the from-zero weights (jaxctrl's default, W(0) = W_o(0) = 0) are then
run over a longer test horizon: J (ISTE) over the training window, the test horizon, and the
tail RMS error of the test run. The claim's judge pairs pre-trained with from-zero over law x
seed on the test horizon's J.
"""

from __future__ import annotations

import numpy as np

from ..stats import median_index
from . import figures
from .items import Item, _fig, _figure_lines, jsonable

LAWS = {"nnaosmc": "otdirm_ch4_smc", "nnaobsmc": "otdirm_ch4", "nnaotsmc": "otdirm_ch5"}
BOUND = 10.0  # |W|, |W_o| per element: the from-zero runs reach about 2 per element in 2 s
# (particles, iterations, training horizon [s], test horizon [s], laws) per mode: the quick
# preview runs the first law only (each law is a compilation of its own)
BUDGETS = {"full": (16, 15, 1.0, 3.0, 3), "quick": (8, 3, 0.3, 0.6, 1), "tiny": (4, 1, 0.1, 0.2, 3)}


def _with_weights(controller, w, w_o):
    import equinox as eqx

    return eqx.tree_at(lambda c: (c.controller.initial_weights, c.observer.initial_weights),
                       controller, (w, w_o), is_leaf=lambda x: x is None)


def _selectors():
    return {"W": lambda c: c.controller.initial_weights, "W_o": lambda c: c.observer.initial_weights}


def _law_run(law, scenario, mode):
    import jax
    import jax.numpy as jnp

    from .. import controllers, metrics, scenarios
    from ..simulate import simulate
    from ..tune.objective import objective
    from ..tune.parallel import run_repeats
    from ..tune.pso import PSO

    particles, iters, t_train, t_test, _ = BUDGETS.get(mode.name, BUDGETS["quick"])
    train = scenarios.make(scenario, t1=t_train)
    base = controllers.make(law, train.plant)
    m, m_o, n = base.controller.network.n_neurons, base.observer.network.n_neurons, train.n_dof
    zero = _with_weights(base, jnp.zeros((m, n)), jnp.zeros((m_o, n)))
    box = {"W": (-BOUND, BOUND), "W_o": (-BOUND, BOUND)}
    obj = objective(train, zero, params=_selectors(), cost="iste", bounds=box)
    seeds = list(range(mode.seeds))
    rep = run_repeats(PSO(n_particles=particles), obj, jnp.stack([jax.random.key(s) for s in seeds]),
                      iters, start="random", share_compiled=True)
    test = scenarios.make(scenario, t1=t_test)
    test_obj = objective(test, zero, params=_selectors(), cost="iste", bounds=box)
    zeros = jnp.zeros(obj.dim)
    # W(0) = 0 and every seed's pre-trained weights in one vmapped test rollout, sampled as
    # the objective samples (save_every=10), so J_test is test_obj(theta) exactly
    thetas = jnp.stack([zeros, *rep.best_thetas])
    batch = jax.vmap(lambda th: simulate(test, test_obj.controller_for(th), save_every=10))(thetas)

    def measures(k, j_train):
        traj = jax.tree_util.tree_map(lambda x: x[k], batch)
        ok = int(traj.status) == 0
        return dict(J_train=float(j_train), J_test=float(test_obj.cost_of(traj)) if ok else float("inf"),
                    status=int(traj.status),
                    tail_rms=metrics.tail_rms(traj.ts, traj.error) if ok
                    else [float("nan")] * n), traj

    from_zero, zero_traj = measures(0, obj(zeros))
    pretrained, trajs = [], []
    for k, (theta, j_train) in enumerate(zip(rep.best_thetas, rep.best_costs), start=1):
        row, traj = measures(k, j_train)
        named = obj.named(theta)
        pretrained.append(dict(row, weight_norm=float(np.linalg.norm(named["W"])),
                               observer_weight_norm=float(np.linalg.norm(named["W_o"]))))
        trajs.append(traj)
    median = median_index([r["J_test"] for r in pretrained])
    return dict(law=law, scenario=scenario, seeds=seeds, from_zero=from_zero, pretrained=pretrained,
                tuned_costs=[float(c) for c in rep.best_costs], n_evals=int(rep.n_evals),  # per seed
                t_train=t_train, t_test=t_test), {f"{law} W(0) = 0": zero_traj,
                                                   f"{law} pre-trained (median seed)": trajs[median]}


def run(mode, out):
    rows, figs = [], []
    n_laws = BUDGETS.get(mode.name, BUDGETS["quick"])[4]
    for law, scenario in list(LAWS.items())[:n_laws]:
        row, traces = _law_run(law, scenario, mode)
        rows.append(row)
        path = _fig(out, f"offline_weights_{law}")
        figures.mse_against_time(traces, out / path, f"{law}: weights pre-trained off-line by PSO "
                                 "against on-line from zero")
        figs.append(path)
    return jsonable({"rows": rows, "figures": figs, "bound": BOUND})


def pairs(result) -> list[tuple[float, float]]:
    """(pre-trained J, from-zero J) on the test horizon, one pair per law x seed."""
    return [(p["J_test"], r["from_zero"]["J_test"]) for r in result["rows"] for p in r["pretrained"]]


def format_result(result, mode) -> str:
    g = lambda v: f"{v:.3g}"  # noqa: E731
    lines = [f"PSO over W(0) and W_o(0) (42 values in [-{result['bound']:g}, {result['bound']:g}]) "
             "on ISTE over the training horizon, from random starts; then both laws adapt on-line. "
             "J: ISTE; tail: RMS error over the last 20 % of the test run.", "",
             "| law | scenario | train / test [s] | evaluations per seed | J test, W(0) = 0 | "
             "J test, pre-trained (each seed) | J train, W(0) = 0 | J train, pre-trained | "
             "tail RMS, W(0) = 0 | tail RMS, pre-trained (median) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        pre = r["pretrained"]
        med = pre[median_index([p["J_test"] for p in pre])]
        lines.append(f"| {r['law']} | {r['scenario']} | {r['t_train']:g} / {r['t_test']:g} | "
                     f"{r['n_evals']} | {g(r['from_zero']['J_test'])} | "
                     f"{', '.join(g(p['J_test']) for p in pre)} | {g(r['from_zero']['J_train'])} | "
                     f"{', '.join(g(p['J_train']) for p in pre)} | "
                     f"{', '.join(g(x) for x in r['from_zero']['tail_rms'])} | "
                     f"{', '.join(g(x) for x in med['tail_rms'])} |")
    return "\n".join([*lines, "", *_figure_lines(result)])


OFFLINE_WEIGHTS = Item("weights.offline", 4, "the NN observer's and approximator's initial weights "
                       "pre-trained off-line by PSO, against on-line from zero (the abstract)", (),
                       run, format_result, (30.0, 840.0), figure_labels=(figures.EXTRA,) * 3)
