"""The digital implementation on the lab arm: zero-order hold, quantisation, noise, saturation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import controllers, digital, scenarios

Q = float(digital.RMCS_220X_RESOLUTION)


def _run(**options):
    scn = scenarios.make("two_link_lab", t1=1.0, **options)
    return jaxctrl.simulate(scn, controllers.make("bsmc", scn.plant))


def test_zero_order_hold_holds_the_torque_for_one_period():
    traj = _run(sample_rate=200.0)  # 5 steps of 1e-3 s per sample
    tau = np.asarray(traj.tau)
    steps = np.flatnonzero(np.any(np.diff(tau, axis=0) != 0, axis=1)) + 1
    assert len(steps) > 100 and np.all(steps % 5 == 0)  # changes only at the samples


def test_quantised_measurement_noise_and_saturation():
    traj = _run(quantisation=Q, torque_limit=0.8)
    counts = np.asarray(traj.outputs["q_measured"]) / Q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.abs(np.asarray(traj.tau)).max() <= 0.8 + 1e-12
    a, b, c = (_run(noise=1e-3, noise_seed=s) for s in (0, 0, 1))
    np.testing.assert_array_equal(np.asarray(a.q), np.asarray(b.q))
    assert not np.array_equal(np.asarray(a.q), np.asarray(c.q))


def test_the_sampled_loop_converges_to_the_continuous_one():
    """ZOH and the encoder's backward difference delay the loop by O(T): the gap to the
    continuous loop shrinks (at least) in proportion to the sample period."""
    def error(**options):
        scn = scenarios.make("two_link_lab", t1=0.5, dt=1e-4, **options)
        return np.asarray(jaxctrl.simulate(scn, controllers.make("bsmc", scn.plant), save_every=10).error)

    cont = error()
    gaps = [np.abs(error(sample_rate=rate) - cont).max() for rate in (1000.0, 5000.0)]
    assert gaps[1] < 0.2 * gaps[0] and gaps[1] < 1e-2 * np.abs(cont).max(), gaps


def test_coarser_effects_cost_tracking():
    mse = lambda t: float(np.mean(np.asarray(t.error) ** 2))  # noqa: E731
    base = mse(_run())
    assert mse(_run(quantisation=Q)) > 10 * base
    assert mse(_run(sample_rate=100.0)) > 10 * base


def test_jit_vmap_grad_through_a_sampled_loop():
    scn = scenarios.make("two_link_lab", t1=0.2, sample_rate=500.0, noise=1e-4)
    ctrl = controllers.make("pd", scn.plant, Kp=50.0, Kd=10.0)

    def cost(kp, noise):
        s = eqx_tree_at(lambda s: s.sampling.noise, scn, noise)
        c = eqx_tree_at(lambda c: c.Kp, ctrl, jnp.full(2, kp))
        traj = jaxctrl.simulate(s, c, save_every=10)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    j = jax.jit(cost)
    batch = jax.vmap(j, in_axes=(None, 0))(50.0, jnp.array([1e-4, 1e-3]))
    np.testing.assert_allclose(batch[0], j(50.0, jnp.asarray(1e-4)), rtol=1e-10)
    g = jax.grad(j)(50.0, jnp.asarray(1e-4))
    h = 1e-3
    fd = (j(50.0 + h, jnp.asarray(1e-4)) - j(50.0 - h, jnp.asarray(1e-4))) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-4)


def eqx_tree_at(where, tree, value):
    import equinox as eqx

    return eqx.tree_at(where, tree, value)


@pytest.mark.parametrize("kwargs, match", [
    (dict(sample_rate=300.0), "whole number"), (dict(sample_rate=-1.0), "'sample_rate'"),
    (dict(quantisation=-0.1), "'quantisation'"), (dict(torque_limit=[1.0, 2.0, 3.0]), "'torque_limit'"),
    (dict(noise=float("nan")), "'noise'"), (dict(noise_seed=1), "needs 'noise'"),
])
def test_bad_sampling_options_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        scenarios.make("two_link_lab", **kwargs)


def test_adaptive_solvers_refuse_a_sampled_loop():
    scn = scenarios.make("two_link_lab", t1=0.1, sample_rate=500.0)
    with pytest.raises(ValueError, match="fixed-step solver"):
        jaxctrl.simulate(scn, controllers.make("pd", scn.plant), solver="tsit5")
