"""A servo's speed limit (`scenarios.make(..., speed_limit=)`, jaxctrl.speed_limit)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctrl import controllers, metrics, scenarios, simulate
from jaxctrl.speed_limit import RPM, governed_acceleration

LIMIT = 10 * RPM  # the RMCS-220X's 10 RPM


def _run(limit, t1=2.0):
    scn = scenarios.make("two_link_lab", speed_limit=limit, t1=t1)
    return simulate(scn, controllers.make("pid", scn.plant))


@pytest.fixture(scope="module")
def free_and_limited():
    return _run(None), _run(LIMIT)


def test_the_joint_speed_never_exceeds_the_limit(free_and_limited):
    free, limited = free_and_limited
    assert int(free.status) == 0 and int(limited.status) == 0
    assert np.abs(np.asarray(free.qd)).max() > 2 * LIMIT  # the limit is active here
    assert np.abs(np.asarray(limited.qd)).max() <= LIMIT * (1 + 1e-12)
    # a joint reaching the limit is held there (not merely slowed below it)
    assert np.isclose(np.abs(np.asarray(limited.qd)).max(), LIMIT, rtol=1e-9)


def test_one_limit_per_joint():
    limits = (2.0, 0.5)
    traj = _run(limits, t1=1.0)
    peaks = np.abs(np.asarray(traj.qd)).max(axis=0)
    assert np.all(peaks <= np.asarray(limits) * (1 + 1e-12))
    assert peaks[1] == pytest.approx(0.5, rel=1e-9)


def test_the_held_joint_stops_accelerating_and_the_reaction_acts_on_it_alone():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 3))
    mass = a @ a.T + 3 * np.eye(3)
    qd = np.array([1.0, -0.2, -1.0])
    qdd = np.array([2.0, 0.7, -3.0])  # joints 0 and 2 at the limit, driven outward
    governed = np.asarray(governed_acceleration(jnp.asarray(mass), jnp.asarray(qd), jnp.asarray(qdd),
                                                jnp.ones(3)))
    assert governed[0] == pytest.approx(0.0, abs=1e-12) and governed[2] == pytest.approx(0.0, abs=1e-12)
    # D (qdd_governed - qdd) is the governor's torque: zero on the free joint
    reaction = mass @ (governed - qdd)
    assert abs(reaction[1]) < 1e-12 and abs(reaction[0]) > 1e-3
    # within the limit, or at it and slowing down: unchanged
    for speed, acc in ((np.array([0.5, 0.2, -0.9]), qdd), (qd, -qdd)):
        out = governed_acceleration(jnp.asarray(mass), jnp.asarray(speed), jnp.asarray(acc), jnp.ones(3))
        np.testing.assert_allclose(np.asarray(out), acc, rtol=0, atol=1e-12)


def test_jit_vmap_and_grad_through_a_speed_limited_rollout():
    base = scenarios.make("two_link_lab", speed_limit=LIMIT, t1=0.5)
    ctrl = controllers.make("pid", base.plant)

    def run(limit):  # ISTE and the peak speed at a traced limit (2,)
        traj = simulate(eqx.tree_at(lambda s: s.speed_limit, base, limit), ctrl)
        return jnp.sum(metrics.iste(traj.ts, traj.error)), jnp.abs(traj.qd).max(axis=0)

    limits = jnp.asarray([[LIMIT, LIMIT], [1.0, 0.5]])  # qd0 = (1, 0)
    costs, peaks = jax.jit(jax.vmap(run))(limits)
    for i in range(2):  # the held set switches on a comparison: rounding moves a switch a step
        np.testing.assert_allclose(float(costs[i]), float(run(limits[i])[0]), rtol=1e-5)
        assert np.all(np.asarray(peaks[i]) <= np.asarray(limits[i]) * (1 + 1e-12))
    cost = lambda v: run(jnp.stack([LIMIT, v]))[0]  # noqa: E731
    g, eps = jax.grad(cost)(0.5), 1e-5
    fd = (cost(0.5 + eps) - cost(0.5 - eps)) / (2 * eps)
    assert abs(float(fd)) > 1e-6 and float(g) == pytest.approx(float(fd), rel=5e-2)


@pytest.mark.parametrize("value, match", [(-1.0, "positive number"), ((1.0, 2.0, 3.0), "2 of them"),
                                          (True, "positive number")])
def test_bad_speed_limits_are_refused(value, match):
    with pytest.raises(ValueError, match=f"'speed_limit'.*{match}"):
        scenarios.make("two_link_lab", speed_limit=value)


def test_a_speed_limit_needs_a_rigid_arm_an_initial_speed_within_it_and_fixed_steps():
    with pytest.raises(ValueError, match="rigid arm"):
        scenarios.make("single_link_ch2", speed_limit=1.0)
    with pytest.raises(ValueError, match="'qd0'.*exceeds"):
        scenarios.make("two_link_lab", speed_limit=0.5)  # qd0 = [1, 0]
    scn = scenarios.make("two_link_lab", speed_limit=LIMIT, t1=0.1)
    with pytest.raises(ValueError, match="speed_limit needs a fixed-step solver"):
        simulate(scn, controllers.make("pid", scn.plant), solver="tsit5")
