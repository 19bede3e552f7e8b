"""The model-based sliding-mode family on its thesis scenarios (default = thesis gains)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from conftest import representative
from jaxctrl.controllers import sig_power, surfaces, switch

# controller: (scenario, overrides, bound on max |e| over the last 20 % of the horizon [rad or m])
CASES = {
    "smc": ("otdirm_ch4_smc", dict(t1=3.0), 1e-4),
    "bsmc": ("otdirm_ch4", dict(t1=3.0), 1e-3),
    "ibsmc": ("otdirm_ch4", dict(t1=5.0), 1e-2),
    "tsmc": ("otdirm_ch5", dict(t1=3.0), 2e-3),
    "btsmc": ("otdirm_ch5", dict(t1=3.0), 1e-4),
    "ibtsmc": ("otdirm_ch5", dict(t1=5.0), 1e-3),  # jaxctrl's tuned gains (printed: 0.064 rad)
    # on two_link_ch3 at the printed 10 % (800 N m) step the printed Ch 3 gains do not track
    # (their switching authority is K_w or K_w / K_d rad/s^2 against ~1000 rad/s^2): the
    # defaults are jaxctrl's tuned gains (tests/test_defaults.py)
    "smcb": ("two_link_ch3", dict(t1=5.0), 5e-3),
    "pidsmcb": ("two_link_ch3", dict(t1=5.0), 1e-4),
}


def _tail_error(traj):
    e = np.abs(np.asarray(traj.error))
    return float(e[int(0.8 * len(e)):].max())


# in the default suite one OTDIRM law of Ch 4, one of Ch 5 and one two-link law; the others
# with the slow checks
@pytest.mark.parametrize("name", representative(list(CASES), ("smc", "btsmc", "pidsmcb")))
def test_tracks_on_thesis_scenario_and_fails_with_flipped_sign(name):
    scenario_name, overrides, bound = CASES[name]
    scn = jaxctrl.scenarios.make(scenario_name, **overrides)
    ctrl = jaxctrl.controllers.make(name, scn.plant)
    traj = jaxctrl.simulate(scn, ctrl, save_every=10)
    assert int(traj.status) == 0
    assert float(jnp.max(jnp.abs(traj.q))) < 10.0
    assert _tail_error(traj) < bound
    assert traj.outputs["s"].shape == traj.q.shape and "tau_c" in traj.outputs
    broken = dataclasses.replace(ctrl, reaching_sign=-1.0)
    bad = jaxctrl.simulate(scn, broken, save_every=10)
    assert int(bad.status) != 0 or _tail_error(bad) > 5 * bound


@pytest.mark.parametrize("name", ["smc", "bsmc", "tsmc", "btsmc"])
def test_reaching_condition_outside_boundary_layer(name):
    """Sampled s^T s_dot < 0 wherever some |s_i| > phi, on the nominal (undisturbed) loop."""
    scenario_name, overrides, _ = CASES[name]
    # otdirm_ch4_smc starts on the reference: start it off so that s leaves the layer
    start = dict(q0=[0.3, 0.7, 0.8]) if scenario_name == "otdirm_ch4_smc" else {}
    scn = jaxctrl.scenarios.make(scenario_name, t1=1.0, disturbance=None, **start)
    ctrl = jaxctrl.controllers.make(name, scn.plant)
    traj = jaxctrl.simulate(scn, ctrl)
    s = np.asarray(traj.outputs["s"])
    s_dot = np.gradient(s, np.asarray(traj.ts), axis=0)
    outside = np.any(np.abs(s) > np.asarray(ctrl.phi), axis=1)
    fraction = np.mean(np.sum(s * s_dot, axis=1)[outside] < 0)
    assert outside.sum() > 10 and fraction > 0.95, fraction


def test_switching_functions():
    x = jnp.array([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(switch("sign", x), np.sign(x))
    np.testing.assert_allclose(switch("tanh", x), np.tanh(x))
    np.testing.assert_allclose(switch("sat", x), [np.tanh(-2), np.tanh(-1), -0.5, 0, 0.5, np.tanh(1), np.tanh(2)])
    np.testing.assert_allclose(switch("clip", x), np.clip(x, -1, 1))
    with pytest.raises(ValueError, match="'switching'"):
        jaxctrl.controllers.make("smc", jaxctrl.plants.make("otdirm"), switching="relay")


def test_terminal_power_finite_with_finite_gradients_at_zero():
    for a in (5 / 3, 2 / 3, 1 / 3):
        f = lambda x: sig_power(x, a)
        assert float(f(0.0)) == 0.0
        assert np.isfinite(float(jax.grad(f)(0.0)))
        assert np.isfinite(float(jax.grad(jax.grad(f))(0.0)))
        np.testing.assert_allclose(f(-0.5), -(0.5**a))
        np.testing.assert_allclose(jax.grad(f)(0.3), a * 0.3 ** (a - 1), rtol=1e-12)
    # gradient with respect to the exponent too
    assert np.isfinite(float(jax.grad(lambda a: sig_power(0.0, a))(5 / 3)))


@pytest.mark.parametrize("surface", [
    surfaces.IntegralBacksteppingSurface(lam1=jnp.ones(3) * 100, lam2=jnp.ones(3) * 20),
    surfaces.BacksteppingTerminalSurface(lam1=jnp.ones(3) * 980, lam2=jnp.ones(3) * 100,
                                         omega1=jnp.ones(3) * 5, omega2=jnp.ones(3) * 3),
    surfaces.BacksteppingTerminalSurface(lam1=jnp.ones(3) * 980, lam2=jnp.ones(3) * 100,
                                         omega1=jnp.ones(3) * 5, omega2=jnp.ones(3) * 3,
                                         lam3=jnp.ones(3) * 540, joint_wise=True),
    surfaces.TerminalSurface(lam=jnp.ones(3) * 200, omega1=jnp.ones(3) * 5, omega2=jnp.ones(3) * 3, form="printed"),
])
def test_surface_terms_finite_at_zero(surface):
    """The (1/s^T) terms are regularised: nothing infinite or NaN at s = 0 (NOTES item 3)."""
    zero = jnp.zeros(3)
    terms = surface(zero, zero, zero)
    for leaf in terms:
        assert np.all(np.isfinite(np.asarray(leaf)))
    g = jax.jacfwd(lambda e: surface(e, zero, zero).v_cross + surface(e, zero, zero).v_eq)(zero)
    assert np.all(np.isfinite(np.asarray(g)))


def test_nonsingular_and_printed_tsmc_surfaces():
    """The printed (5.2) surface decays like (1/lambda)|e|^(5/3) on the surface (NOTES item 2):
    with lambda = 200 the error hardly moves; the nonsingular default converges in ~0.1 s."""
    scn = jaxctrl.scenarios.make("otdirm_ch5", t1=1.0)
    out = {}
    for form in ("nonsingular", "printed"):
        ctrl = jaxctrl.controllers.make("tsmc", scn.plant, surface=form)
        traj = jaxctrl.simulate(scn, ctrl, save_every=10)
        out[form] = np.abs(np.asarray(traj.error))[-1].max()
    assert out["nonsingular"] < 1e-2 < 0.5 < out["printed"]
    with pytest.raises(ValueError, match="omega1"):
        jaxctrl.controllers.make("tsmc", scn.plant, omega1=7.0, omega2=3.0)


@pytest.mark.parametrize("name", ["smc", "smcb", "bsmc", "pidsmcb", "ibsmc", "tsmc", "btsmc",
                                  "ibtsmc", "nnsmc", "nnaobsmc"])
def test_generic_defaults_stabilise_an_untuned_plant(name):
    """On the lab arm (the thesis tuned only BSMC there) the generic defaults track from an
    off-reference start without disturbance."""
    scn = jaxctrl.scenarios.make("two_link_lab", t1=3.0, dt=1e-3, disturbance=None, q0=[0.3, 0.6])
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make(name, scn.plant), save_every=10)
    assert int(traj.status) == 0
    assert _tail_error(traj) < 0.05


def test_reaching_time_of_terminal_surfaces():
    """The nonsingular surface reaches e ~ 0 in the order of the thesis's t_s (0.062-0.064 s, §5.5)."""
    scn = jaxctrl.scenarios.make("otdirm_ch5", t1=0.5, disturbance=None)
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make("tsmc", scn.plant))
    t_reach = np.asarray(jaxctrl.metrics.reaching_time(traj.ts, traj.error, 1e-3))
    predicted = float(jaxctrl.metrics.nonsingular_tsm_reaching_time(0.9, 200.0, 5.0, 3.0))
    assert np.all(t_reach < 0.5) and 0.05 < predicted < 0.15
