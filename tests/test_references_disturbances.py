import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import references as R
from jaxctrl.disturbances import (NoDisturbance, SinusoidalDisturbance, StepDisturbance,
                                  FunctionDisturbance, perturb_parameters)

REFS = [
    R.Sinusoids([[0.09, 0.03], [0.07, 0.056]], [[np.pi, 14 * np.pi], [17 * np.pi, 9 * np.pi]]),
    R.Sinusoids.sin_cos(["sin", "cos", "cos"]),
    R.SmoothedSquare([1.0, 0.5], period=2.0, eps=0.2),
    R.Chirp([0.3], f0=0.1, f1=2.0, duration=5.0),
    R.Triangle([0.5, 1.0], period=2.0),
    R.FunctionReference(lambda t: jnp.stack([t**3, jnp.exp(-t)]), dof=2),
]


@pytest.mark.parametrize("ref", REFS, ids=lambda r: type(r).__name__)
def test_reference_derivatives_match_finite_differences(ref):
    h = 1e-5
    for t in (0.13, 0.77, 1.31, 2.2):
        s = ref(t)
        assert s.q.shape == (ref.n_dof,)
        fd_v = (ref(t + h).q - ref(t - h).q) / (2 * h)
        fd_a = (ref(t + h).qd - ref(t - h).qd) / (2 * h)
        np.testing.assert_allclose(s.qd, fd_v, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(s.qdd, fd_a, rtol=1e-5, atol=1e-4)


def test_sin_cos_closed_form():
    ref = R.Sinusoids.sin_cos(["sin", "cos"])
    s = ref(0.4)
    np.testing.assert_allclose(s.q, [np.sin(0.4), np.cos(0.4)], atol=1e-15)
    np.testing.assert_allclose(s.qd, [np.cos(0.4), -np.sin(0.4)], atol=1e-15)
    np.testing.assert_allclose(s.qdd, [-np.sin(0.4), -np.cos(0.4)], atol=1e-15)
    with pytest.raises(ValueError, match="'kinds'"):
        R.Sinusoids.sin_cos(["tan"])


def test_step_and_triangle_values():
    step = R.Step((1.0,))
    assert float(step(0.0).q[0]) == 1.0 and float(step(-0.1).q[0]) == 0.0
    tri = R.Triangle([1.0], period=4.0)
    np.testing.assert_allclose([tri(t).q[0] for t in (0.0, 1.0, 2.0, 3.0)], [0, 1, 0, -1], atol=1e-12)
    with pytest.raises(ValueError, match="'period'"):
        R.Triangle([1.0], period=0.0)


def test_disturbances():
    step = StepDisturbance.percent_of_max(10.0, 8000.0, 2, t_step=1.0)
    np.testing.assert_allclose(step(0.99, 2), [0, 0])
    np.testing.assert_allclose(step(1.0, 2), [800, 800])
    sine = SinusoidalDisturbance([5.0, 0.5, 0.5], omega=5.0)
    np.testing.assert_allclose(sine(0.3, 3), np.array([5, 0.5, 0.5]) * np.sin(1.5))
    np.testing.assert_allclose(NoDisturbance()(1.0, 3), np.zeros(3))
    np.testing.assert_allclose(FunctionDisturbance(lambda t: 2 * t)(1.5, 2), [3.0, 3.0])
    with pytest.raises(ValueError, match="'percent'"):
        StepDisturbance.percent_of_max(-1.0, 10.0, 2)


def test_friction_sign_and_smooth():
    f = jaxctrl.Friction(viscous=[20.0, 4.0], coulomb=[0.8, 0.16])
    np.testing.assert_allclose(f(jnp.array([1.0, -2.0])), [20.8, -8.16])
    smooth = f.smoothed(1e-3)
    np.testing.assert_allclose(smooth(jnp.array([1.0, -2.0])), [20.8, -8.16])
    g = jax.grad(lambda v: jnp.sum(smooth(v)))(jnp.zeros(2))
    np.testing.assert_allclose(g, [20 + 800.0, 4 + 160.0])


def test_perturb_parameters_under_vmap():
    arm = jaxctrl.plants.make("two_link")
    keys = jax.random.split(jax.random.key(3), 64)
    batch = jax.vmap(lambda k: perturb_parameters(arm, k, 0.1))(keys)
    assert batch.m1.shape == (64,)
    m = np.asarray(batch.m1)
    assert m.min() >= 9.0 and m.max() <= 11.0 and m.std() > 0.3
    np.testing.assert_allclose(batch.g, 9.8)  # gravity is not a plant parameter
    D = jax.vmap(lambda p: p.mass_matrix(jnp.zeros(2)))(batch)
    assert D.shape == (64, 2, 2)
    chain = perturb_parameters(jaxctrl.plants.make("three_link_planar"), keys[0], 0.1)
    assert chain.masses.shape == (3,) and not np.allclose(chain.masses, [5.4, 29.5, 18.5])
    with pytest.raises(ValueError, match="valid parameters"):
        perturb_parameters(arm, keys[0], 0.1, names=["mass"])
    with pytest.raises(ValueError, match="'relative'"):
        perturb_parameters(arm, keys[0], 1.5)


def test_a_proportional_disturbance_scales_the_laws_torque():
    from jaxctrl import controllers, scenarios, simulate
    from jaxctrl.disturbances import ProportionalDisturbance

    d = ProportionalDisturbance(0.1, t_step=1.0)
    np.testing.assert_allclose(np.asarray(d.on_torque(2.0, jnp.array([3.0, -4.0]))), [0.3, -0.4])
    np.testing.assert_allclose(np.asarray(d.on_torque(0.5, jnp.array([3.0, -4.0]))), [0.0, 0.0])
    with pytest.raises(TypeError, match="on_torque"):
        d(2.0, 2)
    scn = scenarios.make("two_link_ch3", t1=1.5, disturbance_form="proportional")
    traj = simulate(scn, controllers.make("smc", scn.plant))
    ts, tau, tau_d = (np.asarray(x) for x in (traj.ts, traj.tau, traj.tau_d))
    np.testing.assert_allclose(tau_d[ts >= 1.0], 0.1 * tau[ts >= 1.0], rtol=1e-12)
    assert np.all(tau_d[ts < 1.0] == 0.0)
    with pytest.raises(ValueError, match="disturbance_form"):
        scenarios.make("two_link_ch3", disturbance_form="ramp")
    with pytest.raises(ValueError, match="'disturbance_form' applies only"):
        scenarios.make("otdirm_ch4", disturbance_form="proportional")


def test_the_printed_feed_forward_cancels_the_disturbance():
    # (2.1)/(2.4) with + tau_d: the law feeds the known disturbance forward, so the plant
    # moves as without it, and the law's torque carries -tau_d
    from jaxctrl import controllers, scenarios, simulate

    runs = {}
    for label, over in (("none", dict(disturbance=None)), ("fed", dict(disturbance_feedforward=True)),
                        ("plain", {})):
        scn = scenarios.make("two_link_ch3", t1=1.5, **over)
        runs[label] = simulate(scn, controllers.make("smc", scn.plant))
    np.testing.assert_allclose(np.asarray(runs["fed"].q), np.asarray(runs["none"].q), atol=1e-12)
    np.testing.assert_allclose(np.asarray(runs["fed"].tau),
                               np.asarray(runs["none"].tau) - np.asarray(runs["fed"].tau_d), atol=1e-9)
    assert np.max(np.abs(np.asarray(runs["plain"].q) - np.asarray(runs["none"].q))) > 1e-6
    with pytest.raises(ValueError, match="'disturbance_feedforward' must be True or False"):
        scenarios.make("two_link_ch3", disturbance_feedforward="yes")
    with pytest.raises(ValueError, match="does not depend on the torque"):
        scenarios.make("two_link_ch3", disturbance_feedforward=True, disturbance_form="proportional")
