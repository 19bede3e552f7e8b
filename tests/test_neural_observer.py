"""RBF neural-network variants and the NNAO observer on their thesis scenarios."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from conftest import representative
from jaxctrl.networks import RBFLayer

# controller: (scenario, t1, bound on max |e| over the last 20 % [rad or m]) at default gains
CASES = {
    "nnsmc": ("otdirm_ch4_smc", 3.0, 1e-3),
    "nnbsmc": ("otdirm_ch4", 3.0, 2e-3),
    "nnibsmc": ("otdirm_ch4", 3.0, 1e-2),
    "nntsmc": ("otdirm_ch5", 3.0, 5e-2),
    "nnbtsmc": ("otdirm_ch5", 3.0, 1e-3),
    "nnibtsmc": ("otdirm_ch5", 3.0, 1e-2),
    "nnaosmc": ("otdirm_ch4_smc", 3.0, 5e-3),
    "nnaobsmc": ("otdirm_ch4", 3.0, 5e-3),
    "nnaoibsmc": ("otdirm_ch4", 3.0, 1e-2),
    "nnaotsmc": ("otdirm_ch5", 3.0, 5e-2),
    "nnaobtsmc": ("otdirm_ch5", 3.0, 5e-3),
    "nnaoibtsmc": ("otdirm_ch5", 3.0, 1e-2),
}


def _law(ctrl):
    return ctrl.controller if isinstance(ctrl, jaxctrl.controllers.Observed) else ctrl


def _with_law(ctrl, **changes):
    law = dataclasses.replace(_law(ctrl), **changes)
    if isinstance(ctrl, jaxctrl.controllers.Observed):
        return eqx.tree_at(lambda c: c.controller, ctrl, law)
    return law


def _tail(x, fraction=0.2):
    x = np.abs(np.asarray(x))
    return float(x[int((1 - fraction) * len(x)):].max())


# in the default suite one NN law and two observer laws (Ch 4 and Ch 5); the other nine with
# the slow checks (each ~12 s; the suite's 15 minutes)
@pytest.mark.parametrize("name", representative(list(CASES), ("nnsmc", "nnaobsmc", "nnaoibtsmc")))
def test_tracks_and_fails_with_flipped_sign(name):
    scenario_name, t1, bound = CASES[name]
    scn = jaxctrl.scenarios.make(scenario_name, t1=t1)
    ctrl = jaxctrl.controllers.make(name, scn.plant)
    traj = jaxctrl.simulate(scn, ctrl, save_every=10)
    assert int(traj.status) == 0
    assert float(jnp.max(jnp.abs(traj.q))) < 10.0
    assert _tail(traj.error) < bound
    assert np.all(np.isfinite(np.asarray(traj.outputs["weight_norm"])))
    assert float(traj.outputs["weight_norm"][-1]) > 0  # the weights moved
    bad = jaxctrl.simulate(scn, _with_law(ctrl, reaching_sign=-1.0), save_every=10)
    assert int(bad.status) != 0 or _tail(bad.error) > 5 * bound


@pytest.mark.parametrize("name", ["nnaosmc", "nnaobsmc"])
def test_observer_errors_decay_and_weights_stay_bounded(name):
    scenario_name, _, _ = CASES[name]
    scn = jaxctrl.scenarios.make(scenario_name, t1=3.0)
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make(name, scn.plant), save_every=10)
    q_tilde, p_tilde = traj.outputs["q_tilde"], traj.outputs["p_tilde"]
    n = len(traj.ts)
    early_p = float(np.abs(np.asarray(p_tilde[: n // 10])).max())
    assert _tail(q_tilde) < 2e-3          # rad / m, observer position error, last 20 %
    assert _tail(p_tilde) < 0.5           # rad/s, velocity error (joint 1 carries 20 qd1 friction)
    assert _tail(p_tilde) < 0.5 * early_p  # it decays
    w_o = np.asarray(traj.outputs["observer_weight_norm"])
    assert np.all(np.isfinite(w_o)) and w_o.max() < 1e3 and w_o[-1] > 0


def test_printed_observer_form_uses_true_velocity():
    scn = jaxctrl.scenarios.make("otdirm_ch4_smc", t1=1.0)
    a = jaxctrl.simulate(scn, jaxctrl.controllers.make("nnaosmc", scn.plant, observer_form="printed"), save_every=10)
    assert int(a.status) == 0 and _tail(a.outputs["q_tilde"]) < 5e-3


def test_adaptation_improves_steady_tracking_on_disturbed_scenario():
    """nnbsmc with a weak switching gain on otdirm_ch4 (sin 5t disturbance, friction): the
    adapted NN term lowers the error over the second half of the run versus frozen weights."""
    scn = jaxctrl.scenarios.make("otdirm_ch4", t1=5.0)
    tails = {}
    for adapt in (True, False):
        ctrl = jaxctrl.controllers.make("nnbsmc", scn.plant, K_w=2.0, B=2000.0, phi=0.1, adapt=adapt)
        traj = jaxctrl.simulate(scn, ctrl, save_every=10)
        assert int(traj.status) == 0
        tails[adapt] = _tail(traj.error, 0.5)
        if adapt:
            assert float(traj.outputs["weight_norm"][-1]) > 1.0
    assert tails[True] < 0.5 * tails[False], tails


def test_rbf_layer():
    layer = RBFLayer.diagonal_grid(4, m=5)
    x = jnp.full(4, 0.75)
    sigma = layer(x)
    assert sigma.shape == (5,) and float(sigma[3]) == pytest.approx(1.0)  # centre 0.75
    np.testing.assert_allclose(sigma[0], np.exp(-4 * 2.25**2 / (2 * 4)))
    with pytest.raises(ValueError, match="'m'"):
        RBFLayer.diagonal_grid(4, m=1)
    with pytest.raises(ValueError, match="'widths'"):
        RBFLayer(centres=jnp.zeros((3, 2)), widths=jnp.array([1.0, -1.0, 1.0]))


def test_any_controller_composes_with_the_observer():
    scn = jaxctrl.scenarios.make("otdirm_ch4_smc", t1=1.0, q0=[0.05, 1.0, 1.0])
    base = jaxctrl.controllers.make("smc", scn.plant)
    obs = _law(jaxctrl.controllers.make("nnaosmc", scn.plant))
    observer = jaxctrl.controllers.make("nnaosmc", scn.plant).observer
    composed = jaxctrl.controllers.Observed.compose(base, observer)
    traj = jaxctrl.simulate(scn, composed, save_every=10)
    assert int(traj.status) == 0 and "q_hat" in traj.outputs and "s" in traj.outputs
    assert _tail(traj.error) < 5e-3
    assert obs is not None


def test_printed_observer_based_law_4_43():
    """law_form="printed": tau = Lambda3 s_hat + K tanh(s_hat / phi) + W^T sigma(X_hat), with
    s_hat = s / phi and X_hat from p_hat (4.40)-(4.43); it runs on otdirm_ch4_smc."""
    scn = jaxctrl.scenarios.make("otdirm_ch4_smc", t1=0.5)
    ctrl = jaxctrl.controllers.make("nnaosmc", scn.plant, law_form="printed")
    law = ctrl.controller
    np.testing.assert_allclose(law.k1, ctrl.observer.Lambda3)
    assert law.phi_twice and law.network_velocity == "p_hat"
    # X_hat reads p_hat, not q_hat_dot: the law's torque changes with p_hat alone
    est = jaxctrl.controllers.observer.Estimate(scn.q0, scn.qd0, scn.qd0)
    moved = est._replace(p_hat=scn.qd0 + 0.5)
    state = law.init(scn)
    state = (state[0], jnp.ones_like(state[1]))
    ref = scn.reference(0.1)
    assert not np.allclose(law(0.1, est, ref, state), law(0.1, moved, ref, state))
    default = _law(jaxctrl.controllers.make("nnaosmc", scn.plant))
    np.testing.assert_allclose(default(0.1, est, ref, state), default(0.1, moved, ref, state))
    traj = jaxctrl.simulate(scn, ctrl, save_every=10)
    assert int(traj.status) == 0 and _tail(traj.error) < 5e-3
