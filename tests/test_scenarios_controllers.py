import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl

SCENARIOS = ["single_link_ch2", "two_link_ch3", "three_link_ch3", "otdirm_ch4_smc", "otdirm_ch4",
             "otdirm_ch5", "two_link_lab"]


def test_scenario_registry():
    assert jaxctrl.scenarios.names() == SCENARIOS + ["joint_tracking"]  # any arm: plant=


def test_scenario_contents():
    s = jaxctrl.scenarios.make("otdirm_ch4_smc")
    np.testing.assert_allclose(s.q0, [0, 1, 1]); np.testing.assert_allclose(s.qd0, [1, 0, 0])
    assert float(s.plant.g) == 9.8 and s.dt == 1e-4
    s = jaxctrl.scenarios.make("otdirm_ch4")
    np.testing.assert_allclose(s.q0, [0.9, 0.1, 0.1]); assert float(s.plant.g) == 9.81
    np.testing.assert_allclose(s.disturbance(0.1, 3), np.array([5, .5, .5]) * np.sin(0.5))
    s = jaxctrl.scenarios.make("two_link_ch3")
    np.testing.assert_allclose(s.disturbance(2.0, 2), [800.0, 800.0])
    np.testing.assert_allclose(s.reference(0.0).q, [0.0, 1.0], atol=1e-15)
    s = jaxctrl.scenarios.make("three_link_ch3")
    np.testing.assert_allclose(s.reference(0.25).q[0], 0.09 * np.sin(np.pi / 4) + 0.03 * np.sin(3.5 * np.pi))
    s = jaxctrl.scenarios.make("two_link_ch3", disturbance_percent=5.0)
    np.testing.assert_allclose(s.disturbance(2.0, 2), [400.0, 400.0])


def test_scenario_overrides():
    s = jaxctrl.scenarios.make("otdirm_ch4", disturbance=None, friction=False, t1=0.5, dt=1e-3,
                               q0=[0.0, 0.0, 0.0], qd0=[0.1, 0.0, 0.0])
    np.testing.assert_allclose(s.disturbance(1.0, 3), 0.0)
    np.testing.assert_allclose(s.plant.friction(jnp.ones(3)), 0.0)
    assert s.n_steps == 500
    s = jaxctrl.scenarios.make("two_link_ch3", plant="two_link_lab")
    assert s.plant.name == "two_link_lab"
    s = jaxctrl.scenarios.make("otdirm_ch4", plant=jaxctrl.plants.make("otdirm_published"))
    assert s.plant.name == "otdirm_published"
    s = jaxctrl.scenarios.make("single_link_ch2", friction=False)  # no Coulomb term to drop: ok
    assert s.n_dof == 1


@pytest.mark.parametrize("kwargs,match", [
    (dict(t1=-1.0), "'t1'"), (dict(dt=0.0), "'dt'"), (dict(q0=[0.0]), "'q0'"),
    (dict(qd0=[1, 2, 3]), "'qd0'"), (dict(plant="scara"), "valid plants"),
    (dict(horizon=3), "unknown parameter"), (dict(t1="long"), "'t1'"),
    (dict(disturbance=3), "'disturbance'"), (dict(plant="otdirm"), "'q0'"),
])
def test_scenario_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        jaxctrl.scenarios.make("two_link_ch3", **kwargs)
    with pytest.raises(ValueError, match="valid scenarios"):
        jaxctrl.scenarios.make("nope")
    with pytest.raises(ValueError, match="'disturbance_percent'"):
        jaxctrl.scenarios.make("otdirm_ch4", disturbance_percent=5)


def test_controller_registry_and_defaults():
    assert {"zero", "pd", "pid"} <= set(jaxctrl.controllers.names())
    two = jaxctrl.controllers.make("pid", jaxctrl.plants.make("two_link"), gains="thesis")
    np.testing.assert_allclose(two.Kp, [814.9, 380.2])  # Table 3.4.2, ISTE
    three = jaxctrl.controllers.make("pid", jaxctrl.plants.make("three_link_planar"), gains="thesis")
    np.testing.assert_allclose(three.Kd, [745.1, 169.7, 871.2])  # Table 3.5.1, ISTE
    generic = jaxctrl.controllers.make("pid", jaxctrl.plants.make("otdirm"))
    np.testing.assert_allclose(generic.Kp, [300.0] * 3)
    flex = jaxctrl.controllers.make("pid", jaxctrl.plants.make("single_link_flexible"))
    assert flex.model.n_dof == 1 and type(flex.model).__name__ == "SingleLinkRigid"
    assert jaxctrl.controllers.gain_names("pid") == ("Kp", "Ki", "Kd")


@pytest.mark.parametrize("name,gains,match", [
    ("pid", dict(Kp=-1.0), "'Kp'"), ("pid", dict(Ki=-1.0), "'Ki'"), ("pd", dict(Kd=0.0), "'Kd'"),
    ("pid", dict(Kp=[1.0, 2.0, 3.0]), "shape"), ("pid", dict(Kx=1.0), "unknown parameter"),
    ("zero", dict(Kp=1.0), "unknown parameter"), ("lqr", {}, "valid controllers"),
])
def test_controller_errors(name, gains, match):
    with pytest.raises(ValueError, match=match):
        jaxctrl.controllers.make(name, jaxctrl.plants.make("two_link"), **gains)


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_scenario_runs_with_pid(name):
    scn = jaxctrl.scenarios.make(name, t1=0.2, dt=1e-3)
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make("pid", scn.plant), save_every=10)
    assert int(traj.status) == 0
    assert np.all(np.isfinite(np.asarray(traj.tau)))
