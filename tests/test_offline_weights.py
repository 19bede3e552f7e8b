"""Initial NN weights (`initial_weights`), the off-line PSO of them (`weights.offline`) and the
claim it judges."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctrl import controllers, scenarios
from jaxctrl.simulate import simulate
from jaxctrl.thesis import claims, offline_weights
from jaxctrl.thesis.items import TINY
from jaxctrl.tune.objective import objective


@pytest.fixture(scope="module")
def law():
    scn = scenarios.make("otdirm_ch4", t1=0.05)
    return scn, controllers.make("nnaobsmc", scn.plant)


@pytest.mark.slow  # three rollouts' compiles; the shape checks below stay in the default suite
def test_initial_weights_are_the_weights_state_starts_from(law):
    scn, base = law
    m, n = base.controller.network.n_neurons, scn.n_dof
    w, w_o = jnp.full((m, n), 0.5), jnp.linspace(-1.0, 1.0, m * n).reshape(m, n)
    pre = offline_weights._with_weights(base, w, w_o)
    (obs_state, (_, weights)) = pre.init(scn)
    np.testing.assert_array_equal(weights, w)
    np.testing.assert_array_equal(obs_state[2], w_o)
    # zeros given are the default exactly; other weights change the closed loop
    zero = offline_weights._with_weights(base, jnp.zeros((m, n)), jnp.zeros((m, n)))
    a, b, c = (simulate(scn, k, save_every=50) for k in (base, zero, pre))
    np.testing.assert_array_equal(a.q, b.q)
    assert np.max(np.abs(np.asarray(a.tau) - np.asarray(c.tau))) > 1e-3


def test_initial_weights_of_the_wrong_shape_are_refused(law):
    scn, base = law
    net = base.controller.network
    with pytest.raises(ValueError, match="'initial_weights' must be None or an array of shape"):
        eqx.tree_at(lambda c: c.controller.initial_weights, base, jnp.zeros((net.n_neurons + 1, 3)),
                    is_leaf=lambda x: x is None).controller.__check_init__()
    wrong = offline_weights._with_weights(base, jnp.zeros((net.n_neurons, 2)), jnp.zeros((net.n_neurons, 3)))
    with pytest.raises(ValueError, match="has 2 columns, the scenario has 3 joints"):
        wrong.init(scn)


@pytest.mark.slow  # an objective's and a rollout's compiles
def test_the_weights_are_tuned_through_selectors_as_the_rollout_sees_them(law):
    scn, base = law
    m, n = base.controller.network.n_neurons, scn.n_dof
    zero = offline_weights._with_weights(base, jnp.zeros((m, n)), jnp.zeros((m, n)))
    obj = objective(scn, zero, params=offline_weights._selectors(), cost="iste",
                    bounds={"W": (-10.0, 10.0), "W_o": (-10.0, 10.0)})
    assert obj.dim == 2 * m * n
    theta = jnp.linspace(-2.0, 2.0, obj.dim)
    named = obj.named(theta)
    assert np.shape(named["W"]) == (m, n) and np.shape(named["W_o"]) == (m, n)
    direct = offline_weights._with_weights(base, jnp.asarray(named["W"]), jnp.asarray(named["W_o"]))
    np.testing.assert_allclose(float(obj(theta)), float(obj.cost_of(simulate(scn, direct, save_every=10))),
                               rtol=1e-12)


def test_the_offline_judge_pairs_law_and_seed():
    def row(law, zero, pre):
        return dict(law=law, seeds=list(range(len(pre))), from_zero=dict(J_test=zero),
                    pretrained=[dict(J_test=p) for p in pre])

    result = {"rows": [row("nnaosmc", 2.0, [1.0, 1.5, 1.9]), row("nnaobsmc", 3.0, [2.0, 2.5, 2.9])]}
    found = {c["id"]: c for c in claims.claims({"weights.offline": result}, "full")}["weights_offline_pso"]
    assert found["verdict"] == "holds" and found["seeds"] == 3 and "6 of 6 pairs" in found["evidence"]
    result["rows"][1]["pretrained"] = [dict(J_test=4.0)] * 3  # worse on one law: half the pairs
    found = {c["id"]: c for c in claims.claims({"weights.offline": result}, "full")}["weights_offline_pso"]
    assert found["verdict"] == "partly holds" and "fails: nnaobsmc seed 0" in found["evidence"]
    missing = {c["id"]: c for c in claims.claims({}, "full")}["weights_offline_pso"]
    assert missing["verdict"] == "not run"


@pytest.mark.slow  # three laws' PSO compiles (~60 s)
def test_the_offline_item_runs_and_is_judged(tmp_path):
    result = offline_weights.run(TINY, tmp_path)
    assert [r["law"] for r in result["rows"]] == list(offline_weights.LAWS)
    for r in result["rows"]:
        assert r["from_zero"]["status"] == 0 and len(r["pretrained"]) == TINY.seeds
        assert all(np.isfinite(p["J_test"]) for p in r["pretrained"])
    assert all((tmp_path / f).is_file() for f in result["figures"])
    found = {c["id"]: c for c in claims.claims({"weights.offline": result}, "tiny")}["weights_offline_pso"]
    assert found["verdict"] in claims.VERDICTS[:3]
    assert "| nnaosmc | otdirm_ch4_smc |" in offline_weights.format_result(result, TINY)
    # the one vmapped test rollout gives each theta the test objective's own cost
    row = result["rows"][0]
    test = scenarios.make(row["scenario"], t1=row["t_test"])
    base = controllers.make(row["law"], test.plant)
    m, m_o = base.controller.network.n_neurons, base.observer.network.n_neurons
    zero = offline_weights._with_weights(base, jnp.zeros((m, test.n_dof)), jnp.zeros((m_o, test.n_dof)))
    box = {"W": (-offline_weights.BOUND, offline_weights.BOUND), "W_o": (-offline_weights.BOUND, offline_weights.BOUND)}
    test_obj = objective(test, zero, params=offline_weights._selectors(), cost="iste", bounds=box)
    np.testing.assert_allclose(row["from_zero"]["J_test"], float(test_obj(jnp.zeros(test_obj.dim))), rtol=1e-9)
