"""The step an arm's joint damping needs (`jaxctrl.step_size`): the fastest friction mode's
rate against a closed form and SciPy's generalised eigenvalues, the ladder, and a stiff joint
that RK4 at 1 ms cannot hold where `joint_tracking`'s own step does."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import jaxctrl
from jaxctrl import controllers, plants, scenarios, step_size

pytest.importorskip("yourdfpy")

ONE_JOINT = """<robot name="one_joint">
  <link name="base"/>
  <link name="rotor"><inertial><origin xyz="0 0 0"/><mass value="1.0"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="{J}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="revolute"><parent link="base"/><child link="rotor"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="5"/>
    <dynamics damping="{b}" friction="0"/></joint>
</robot>"""

TWO_JOINTS = """<robot name="two_joints">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="2.0"/>
    <inertia ixx="1e-3" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.1 0.02 0"/><mass value="0.3"/>
    <inertia ixx="1e-4" iyy="2e-4" izz="3e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="20" velocity="5"/>
    <dynamics damping="0.5" friction="0.1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="5" velocity="5"/>
    <dynamics damping="0.8" friction="0.1"/></joint>
</robot>"""


def _one_joint(J, b, friction=True):
    return plants.from_urdf(ONE_JOINT.format(J=J, b=b), friction=friction)


def test_one_joint_rate_is_damping_over_inertia():
    assert step_size.friction_rate(_one_joint(2e-4, 3.0)) == pytest.approx(3.0 / 2e-4, rel=1e-12)
    assert step_size.friction_rate(_one_joint(2e-4, 0.0)) == 0.0


def test_rate_is_the_largest_generalised_eigenvalue():
    """max eig of D(q)^-1 B at random q, against SciPy's eigh(B, D); Coulomb terms (sign at
    rest) add nothing."""
    arm = plants.from_urdf(TWO_JOINTS)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(-1.5, 1.5, 2)
        D = np.asarray(arm.mass_matrix(jnp.asarray(q)))
        expected = scipy.linalg.eigh(np.diag([0.5, 0.8]), D, eigvals_only=True).max()
        assert step_size.friction_rate(arm, q) == pytest.approx(expected, rel=1e-10)


def test_damping_rate_of_a_unit_feedback_is_the_largest_inverse_inertia():
    """damping_rate(arm, I) = lambda_max(D^-1), k times it for k I."""
    arm = plants.from_urdf(TWO_JOINTS)
    q = np.array([0.3, -0.7])
    D = np.asarray(arm.mass_matrix(jnp.asarray(q)))
    expected = np.linalg.eigvalsh(np.linalg.inv(D)).max()
    assert step_size.damping_rate(arm, np.eye(2), q) == pytest.approx(expected, rel=1e-10)
    assert step_size.damping_rate(arm, 2.5 * np.eye(2), q) == pytest.approx(2.5 * expected,
                                                                            rel=1e-10)


@pytest.mark.parametrize("rate, dt", [(0.0, 1e-3), (1.9e3, 1e-3), (2.1e3, 5e-4), (9e3, 2e-4),
                                      (1.5e4, 1e-4), (3e5, 5e-6)])
def test_the_ladder(rate, dt):
    """1 ms, or the largest step of the 1-2-5 series with dt * rate <= 2 (rate = b / J)."""
    arm = _one_joint(1e-4, rate * 1e-4)
    assert step_size.friction_step(arm) == dt
    assert scenarios.make("joint_tracking", plant=arm).dt == dt
    assert scenarios.make("joint_tracking", plant=arm, dt=1e-3).dt == 1e-3  # an override wins


def test_a_traced_plant_keeps_the_loaded_arms_rates():
    """Inside a trace (parameters not yet numbers) the rates are those `from_urdf` kept for the
    arm as loaded, so the step and the sized gains are the same inside `jit` as outside; a
    traced arm without them (no effort limits: no sizing either) falls back to the default."""
    arm = _one_joint(1e-4, 1.5)
    bare = plants.from_urdf(ONE_JOINT.format(J=1e-4, b=1.5).replace('effort="10"', 'effort="0"'))
    assert arm.nominal_rates[0] == pytest.approx(1.5e4, rel=1e-10) and bare.nominal_rates is None

    def steps(plant, masses):
        traced = eqx.tree_at(lambda a: a.masses, plant, masses)
        return jnp.asarray([step_size.friction_rate(traced), step_size.friction_step(traced),
                            controllers.defaults("nnsmc", traced)["k1"]])

    for plant in (arm, bare):
        inside = np.asarray(jax.jit(lambda m, p=plant: steps(p, m))(plant.masses))
        outside = np.asarray(steps(plant, plant.masses))
        if plant is arm:
            np.testing.assert_allclose(inside, outside, rtol=1e-12)
            assert outside[1] == 1e-4
        else:
            assert np.isnan(inside[0]) and inside[1] == 1e-3


def test_a_stiff_joint_diverges_at_1ms_and_tracks_at_its_own_step():
    """A light rotor (J = 1e-4 kg m^2) with 1.5 N m s of damping: a mode at 1.5e4 /s. PD whose
    model leaves the damping out (so the closed loop keeps that mode) blows up at 1 ms, which
    RK4 cannot damp (1.5e4 * 1e-3 = 15 > 2.785), and at the scenario's 1e-4 s keeps the lag
    the uncompensated damping leaves, b |qd_d| / (J K_p) = 1.5 * 0.5 / (1e-4 * 250^2) = 0.12."""
    arm, model = _one_joint(1e-4, 1.5), _one_joint(1e-4, 1.5, friction=False)
    ctrl = controllers.make("pd", model)
    tails = {}
    for dt in (None, 1e-3):
        scn = scenarios.make("joint_tracking", plant=arm, t1=0.5, torque_limit=False,
                             **({} if dt is None else {"dt": dt}))
        traj = jaxctrl.simulate(scn, ctrl, save_every=max(1, round(1e-2 / scn.dt)))
        tails[scn.dt] = float(np.max(np.abs(np.asarray(traj.error)[-10:])))
    assert set(tails) == {1e-4, 1e-3}
    assert not np.isfinite(tails[1e-3]) or tails[1e-3] > 1e3
    assert tails[1e-4] < 0.13


def test_the_robots_steps():
    """The xArm7's wrist (1.5e4 /s) and the Z1 (3.3e3 /s) get finer steps; the Panda keeps 1 ms."""
    steps = {name: scenarios.make("joint_tracking", plant=plants.robot(name)).dt
             for name in ("panda", "ur5", "xarm7", "z1")}
    assert steps == {"panda": 1e-3, "ur5": 1e-3, "xarm7": 1e-4, "z1": 5e-4}


@pytest.mark.slow
@pytest.mark.parametrize("name, tail", [("pid", 2e-3), ("smcb", 1e-2), ("ibsmc", 1e-3),
                                        ("tsmc", 3e-2)])
def test_xarm7_holds_the_step_at_its_own_step(name, tail):
    """At 1 ms PID (and PD, TSMC, generic SMCB) diverged on the xArm7 at the step; at its 1e-4 s
    each of these holds it (the sliding-mode laws with their boundary layers' offsets: with the
    1 ms layer rate SMCB sat 0.062 rad off and TSMC 1.53 rad, at 1e4 /s 0.0062 and 0.156, and
    TSMC 0.016 with its sized lambda = 100)."""
    arm = plants.robot("xarm7")
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)
    traj = jaxctrl.simulate(scn, controllers.make(name, arm), save_every=100)
    error = np.asarray(traj.error)
    assert np.all(np.isfinite(error))
    assert np.sqrt(np.mean(error[-50:] ** 2, axis=0)).max() < tail
