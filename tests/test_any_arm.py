"""Any arm in the loop: the thesis's 2-DOF arm as a URDF equals the closed form, energy is
conserved without friction, the `joint_tracking` scenario keeps to the URDF's limits, robots by
name, and `--urdf` on the command line."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import controllers, plants, scenarios, tune
from jaxctrl.cli import main
from jaxctrl.fast_paths import FastPaths

pytest.importorskip("yourdfpy")

TWO_LINK_URDF = """<robot name="two_link_urdf">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="{h1} 0 0"/><mass value="{m1}"/>
    <inertia ixx="1e-3" iyy="{i1}" izz="{i1}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link2"><inertial><origin xyz="{h2} 0 0"/><mass value="{m2}"/>
    <inertia ixx="1e-3" iyy="{i2}" izz="{i2}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="8000" velocity="5"/></joint>
  <joint name="elbow" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="{L1} 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="8000" velocity="5"/></joint>
</robot>"""


def _two_link_urdf(m1=10.0, m2=10.0, L1=0.5, L2=0.5):
    text = TWO_LINK_URDF.format(m1=m1, m2=m2, L1=L1, h1=L1 / 2, h2=L2 / 2,
                                i1=m1 * L1 ** 2 / 12, i2=m2 * L2 ** 2 / 12)
    # (3.24): angles from the horizontal x axis, gravity in the plane of motion (-y)
    return plants.from_urdf(text, gravity=(0.0, -9.8, 0.0))


def test_thesis_two_link_as_urdf_equals_closed_form():
    arm, closed = _two_link_urdf(), plants.two_link()
    assert arm.joint_names == ("shoulder", "elbow")
    rng = np.random.default_rng(0)
    for _ in range(5):
        q, qd, tau = (jnp.asarray(rng.uniform(-2, 2, 2)) for _ in range(3))
        np.testing.assert_allclose(arm.mass_matrix(q), closed.mass_matrix(q), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.coriolis(q, qd), closed.coriolis(q, qd), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.coriolis_torque(q, qd), closed.coriolis_torque(q, qd),
                                   rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(arm.gravity(q), closed.gravity(q), rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau),
                                   closed.forward_dynamics(q, qd, tau), rtol=1e-12, atol=1e-11)


def test_energy_is_conserved_without_friction():
    """A URDF arm falling freely (no torque, no friction) keeps T + V up to RK4's error: the
    drift falls by about 2^4 when the step halves (the pendulum whips up to 75 rad/s)."""
    arm = plants.robot("double_pendulum", friction=False)
    n = arm.n_dof
    drift = []
    for dt in (1e-3, 5e-4):
        scn = scenarios.Scenario(
            plant=arm, reference=jaxctrl.references.Sinusoids(np.zeros((n, 1)), np.ones((n, 1))),
            disturbance=jaxctrl.disturbances.as_disturbance(None), q0=jnp.array([0.7, -0.4]),
            qd0=jnp.array([0.5, 0.0]), t1=1.0, dt=dt)
        traj = jaxctrl.simulate(scn, controllers.make("zero", arm))
        energy = jax.vmap(arm.energy)(traj.q, traj.qd)
        drift.append(float(jnp.max(jnp.abs(energy - energy[0]))) / abs(float(energy[0])))
        assert float(jnp.max(jnp.abs(traj.qd))) > 10.0  # it did move
    assert drift[1] < 2e-7 and drift[0] / drift[1] > 10.0, drift


def test_joint_tracking_keeps_to_the_limits():
    arm = plants.robot("panda")
    scn = scenarios.make("joint_tracking", plant=arm)
    ts = jnp.linspace(0.0, scn.t1, 501)
    ref = jax.vmap(scn.reference)(ts)
    lower, upper = np.asarray(arm.position_limits).T
    assert np.all(np.asarray(ref.q) >= lower) and np.all(np.asarray(ref.q) <= upper)
    assert np.all(np.abs(np.asarray(ref.qd)) <= 0.5 * np.asarray(arm.velocity_limits) + 1e-12)
    assert np.all(np.ptp(np.asarray(ref.q), axis=0) > 0)  # every joint moves
    np.testing.assert_allclose(scn.q0, ref.q[0], atol=1e-12)
    np.testing.assert_allclose(scn.qd0, ref.qd[0], atol=1e-12)  # starts on the reference
    np.testing.assert_allclose(scn.sampling.torque_limit, arm.effort_limits)
    np.testing.assert_allclose(scn.disturbance(2.0, arm.n_dof), 0.1 * arm.effort_limits)
    np.testing.assert_allclose(scn.disturbance(0.5, arm.n_dof), 0.0)
    half = scenarios.make("joint_tracking", plant=arm, disturbance_percent=5.0, torque_limit=False)
    assert half.sampling is None
    np.testing.assert_allclose(half.disturbance(2.0, arm.n_dof), 0.05 * arm.effort_limits)
    digital = scenarios.make("joint_tracking", plant=arm, sample_rate=500.0)
    assert digital.sampling.sample_rate == 500.0


def test_a_six_joint_arm_tracks_batched_and_alone_alike():
    """SMCB (generic gains) on the UR5 without the step, started 0.05 rad off the reference: a
    vmapped batch (the large-arm fast paths, D solved by Cholesky entry by entry, its terms
    computed once) gives the single rollouts' costs, and tracks. (Started on the reference the
    errors stay at 1e-11 rad, where two orders of the same arithmetic differ by 1e-7.)"""
    arm = plants.robot("ur5")
    start = scenarios.make("joint_tracking", plant=arm).q0
    scn = scenarios.make("joint_tracking", plant=arm, t1=0.5, disturbance=None, q0=start + 0.05)

    def cost(K_w, batched):
        ctrl = controllers.make("smcb", arm, gains="generic", K_w=K_w)
        traj = jaxctrl.simulate(scn, ctrl, save_every=10, batched=batched)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error)), jnp.max(jnp.abs(traj.error[-10:]))

    gains = jnp.array([40.0, 60.0])
    batch = jax.jit(jax.vmap(lambda k: cost(k, True)))(gains)
    single = jax.jit(lambda k: cost(k, False))  # compiled once for both gains
    alone = [single(k) for k in gains]
    np.testing.assert_allclose(batch[0], [a[0] for a in alone], rtol=1e-8)
    assert float(jnp.max(batch[1])) < 1e-2


def test_float32_rollout_of_a_urdf_arm_stays_float32():
    """The 6x6 arrays' constants take the state's dtype: a float32 rollout is float32 through
    and follows the float64 one."""
    arm = plants.robot("ur5")
    scn = scenarios.make("joint_tracking", plant=arm, t1=0.05)
    ctrl = controllers.make("smcb", arm, gains="generic")
    t32 = jaxctrl.simulate(scn, ctrl, dtype=jnp.float32, save_every=10)
    t64 = jaxctrl.simulate(scn, ctrl, save_every=10)
    assert t32.q.dtype == t32.tau.dtype == jnp.float32
    np.testing.assert_allclose(t32.q, t64.q, atol=1e-5)


def test_reverse_gradient_through_a_urdf_rollout_equals_finite_differences():
    """jax.grad of ISTE through one rollout of a URDF arm (the tree on 6x6 arrays) against
    central differences, from 0.02 rad off the reference."""
    arm = plants.from_urdf(plants.urdf.robot_path("panda"), tip="panda_link4")
    start = scenarios.make("joint_tracking", plant=arm, t1=0.05)
    scn = scenarios.make("joint_tracking", plant=arm, t1=0.05, q0=start.q0 + 0.02)

    def cost(p):
        ctrl = controllers.make("smcb", arm, gains="generic", lam=p[0], K_w=p[1], phi=p[2])
        traj = jaxctrl.simulate(scn, ctrl, save_every=10)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    p = jnp.array([10.0, 50.0, 0.05])
    grad = jax.jit(jax.grad(cost))(p)
    value, h = jax.jit(cost), 1e-5 * p
    central = [(value(p.at[i].add(h[i])) - value(p.at[i].add(-h[i]))) / (2 * h[i]) for i in range(3)]
    np.testing.assert_allclose(grad, central, rtol=1e-5)
    assert float(jnp.min(jnp.abs(grad))) > 0


def test_joint_tracking_errors():
    with pytest.raises(ValueError, match="'plant' is required"):
        scenarios.make("joint_tracking")
    with pytest.raises(ValueError, match="must be a manipulator"):
        scenarios.make("joint_tracking", plant=plants.single_link_flexible())


def test_robots_by_name():
    assert plants.robot("ur5").joint_names[0] == "shoulder_pan_joint"
    assert plants.robot("ur5").name == "ur5"
    with pytest.raises(ValueError, match="unknown robot 'nope'"):
        plants.robot("nope")


def test_large_arms_roll_out_without_entry_state_or_unrolled_stages():
    paths = FastPaths().for_rollout(batched=True, n_dof=6)
    assert not paths.entry_state and not paths.unrolled_stages and paths.trig
    small = FastPaths().for_rollout(batched=True, n_dof=3)
    assert small.entry_state and small.unrolled_stages


def test_scalar_tree_only_in_plain_batches():
    """The tree's scalar algebra runs in batched rollouts that no gradient goes through: one
    rollout, a gradient's rollouts and the plain paths run on 6x6 arrays (which equal it,
    tests/test_urdf.py)."""
    assert FastPaths().for_rollout(batched=True, n_dof=9).scalar_tree
    assert not FastPaths().for_rollout(batched=False, n_dof=9).scalar_tree
    assert not FastPaths.plain().scalar_tree
    scn = scenarios.make("joint_tracking", plant=plants.robot("ur5"), t1=0.02)
    objective = tune.objective(scn, "smcb", "K_w", fast_paths=FastPaths())
    assert objective.fast_paths.scalar_tree
    assert not tune.batch.differentiated(objective).fast_paths.scalar_tree
    assert tune.batch.differentiated(objective).fast_paths.trig
    with pytest.raises(ValueError, match="'scalar_tree' must be True or False"):
        FastPaths(scalar_tree=1)


def test_terms_computed_once_in_batches_of_large_arms():
    """"computed_once" is on in batched rollouts of arms of 5 joints or more only, leaves the
    values as they are (bitwise), and puts its divisions into the batched program: the UR5's
    D entries, joint forces and the two substitutions (the batch's agreement with single
    rollouts is test_a_six_joint_arm_tracks_batched_and_alone_alike)."""
    from jaxctrl.fast_paths import COMPUTED_ONCE_DOF, kernels

    assert FastPaths().for_rollout(batched=True, n_dof=COMPUTED_ONCE_DOF).computed_once
    assert not FastPaths().for_rollout(batched=True, n_dof=COMPUTED_ONCE_DOF - 1).computed_once
    assert not FastPaths().for_rollout(batched=False, n_dof=9).computed_once
    assert not FastPaths.plain().computed_once
    values = ([jnp.array([1e-300, -0.0, 3.5]), 2.0], (jnp.array([jnp.inf, jnp.nan, -7.25]),))
    with kernels.active(FastPaths()):
        kept = kernels.computed_once(values, jnp.array(0.3))
    assert kept[0][1] == 2.0 and isinstance(kept[0][1], float)  # constants stay Python floats
    for a, b in ((values[0][0], kept[0][0]), (values[1][0], kept[1][0])):
        np.testing.assert_array_equal(np.asarray(a).view(np.int64), np.asarray(b).view(np.int64))

    arm = plants.robot("ur5")
    scn = scenarios.make("joint_tracking", plant=arm, t1=0.002)

    def divisions(paths):
        def cost(K_w):
            ctrl = controllers.make("smcb", arm, gains="generic", K_w=K_w)
            traj = jaxctrl.simulate(scn, ctrl, batched=True, fast_paths=paths)
            return jnp.sum(traj.error)
        return jax.jit(jax.vmap(cost)).lower(jnp.ones(2)).as_text().count("stablehlo.divide")

    added = divisions(FastPaths()) - divisions(FastPaths(computed_once=False))
    n = arm.n_dof
    assert added >= n * (n + 1) // 2 + n  # at least D's distinct entries and h, once per evaluation
    with pytest.raises(ValueError, match="'computed_once' must be True or False"):
        FastPaths(computed_once=1)


def test_cli_simulate_urdf(tmp_path, capsys):
    path = plants.urdf.robot_path("double_pendulum")
    code = main(["simulate", "--urdf", path, "--controller", "pd", "--gains", "generic",
                 "--t1", "2", "--out", str(tmp_path)])
    assert code == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["scenario"] == "joint_tracking" and metrics["status"] == 0
    assert max(metrics["metrics"]["max|e|"]) < 0.05  # the generic PD tracks through the 10 % step
    assert "pd on joint_tracking" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["simulate", "tune", "compare"])
def test_cli_urdf_errors_before_compiling(command, capsys):
    assert main([command, "--urdf", "no/such/file.urdf"]) == 2
    assert "--urdf: no such file" in capsys.readouterr().err
    assert main([command, "--urdf", "ur5", "--scenario", "two_link_ch3"]) == 2
    assert "--urdf goes with --scenario joint_tracking" in capsys.readouterr().err


def test_default_gains_are_sized_to_the_arm():
    """On an arm the thesis never tuned, "default" raises K_w to twice the largest joint
    acceleration of the 10 % effort step at the middle of the ranges (the reaching condition,
    with D^-1 from numpy here) and phi to K_w / (1000 /s); the model-based laws' surface slopes
    to 250 /s and their integral gains to 2500 /s^2 (PIDSMCB's gains in units of K_d); TSMC's
    nonsingular surface, an error, has phi divided by lambda instead, its printed one (a rate)
    not; the neural laws, laws without K_w, and the generic set keep the generic gains."""
    arm = plants.robot("panda")
    lower, upper = np.asarray(arm.position_limits).T
    D = np.asarray(arm.mass_matrix(jnp.asarray(0.5 * (lower + upper))))
    largest = np.abs(np.linalg.solve(D, 0.1 * np.asarray(arm.effort_limits))).max()
    sized, generic = controllers.defaults("smcb", arm), controllers.defaults("smcb", arm, "generic")
    np.testing.assert_allclose(sized["K_w"], 2.0 * largest, rtol=1e-10)
    np.testing.assert_allclose(sized["phi"], sized["K_w"] / 1000.0, rtol=1e-12)
    assert sized["lam"] == 250.0 and generic["lam"] == 10.0 and generic["K_w"] < sized["K_w"]
    assert {k: controllers.defaults("ibsmc", arm)[k] for k in ("lam1", "lam2")} == dict(
        lam1=250.0, lam2=2500.0)
    assert controllers.defaults("ibtsmc", arm)["lam3"] == 2500.0
    assert controllers.defaults("btsmc", arm)["lam2"] == controllers.defaults(
        "btsmc", arm, "generic")["lam2"]
    pidsmcb = controllers.defaults("pidsmcb", arm)
    np.testing.assert_allclose(pidsmcb["K_w"], 2.0 * largest * pidsmcb["Kd"], rtol=1e-10)
    assert (pidsmcb["Kp"], pidsmcb["Ki"]) == (250.0 * pidsmcb["Kd"], 2500.0 * pidsmcb["Kd"])
    tsmc = controllers.defaults("tsmc", arm)
    assert tsmc["lam"] == 100.0
    np.testing.assert_allclose(tsmc["phi"], tsmc["K_w"] / (1000.0 * tsmc["lam"]), rtol=1e-12)
    np.testing.assert_allclose(controllers.make("tsmc", arm, surface="printed").phi,
                               tsmc["K_w"] / 1000.0, rtol=1e-12)
    nnsmc = controllers.defaults("nnsmc", arm)
    assert nnsmc["lam"] == 10.0 and nnsmc["K_w"] == sized["K_w"]
    # computed torque: PD's error dynamics a double pole at 250 /s, PID's a third at 10 /s
    pd, pid = controllers.defaults("pd", arm), controllers.defaults("pid", arm)
    assert pd == dict(Kp=250.0 ** 2, Kd=500.0)
    np.testing.assert_allclose(np.poly([-250.0, -250.0, -10.0])[1:],
                               [pid["Kd"], pid["Kp"], pid["Ki"]], rtol=1e-12)
    # an arm without effort limits keeps every generic gain
    pendulum = plants.robot("double_pendulum")
    for name in ("pd", "pid", "smcb", "pidsmcb", "tsmc"):
        assert controllers.defaults(name, pendulum) == controllers.defaults(name, pendulum,
                                                                            "generic")


def test_sized_layer_follows_the_arms_step():
    """The xArm7's wrist damping takes joint_tracking to 1e-4 s; there the sized model-based
    layers run at 1e4 /s (K_w / phi, ten times the 1 ms rate; TSMC's divided by lambda as on the
    Panda), which cuts the step's error tenfold; the neural laws keep 1000 /s."""
    arm = plants.robot("xarm7")
    assert scenarios.make("joint_tracking", plant=arm).dt == 1e-4
    smcb, tsmc = controllers.defaults("smcb", arm), controllers.defaults("tsmc", arm)
    np.testing.assert_allclose(smcb["phi"], smcb["K_w"] / 1e4, rtol=1e-12)
    np.testing.assert_allclose(tsmc["phi"], tsmc["K_w"] / (1e4 * tsmc["lam"]), rtol=1e-12)
    nnsmc = controllers.defaults("nnsmc", arm)
    assert nnsmc["K_w"] == smcb["K_w"]
    np.testing.assert_allclose(nnsmc["phi"], nnsmc["K_w"] / 1000.0, rtol=1e-12)


def test_neural_damping_gain_and_observer_are_sized():
    """The neural laws' k1 s is a velocity feedback of rate k1 lambda_max(D^-1): on the UR10
    (last wrist 5e-4 kg m^2) the generic k1 = 2.5 gives 4950 /s, and the observer variant
    diverges at 1 ms before the step; sized, k1 = 1000 /s / lambda_max(D(q_c)^-1) (numpy here).
    Its NNAO, at the generic Lambda1 = Lambda3 = 200, then misses the step's D^-1 d / Lambda2 on
    the wrist (0.25 rad); sized to 1000 /s the law holds the step to about 1 cm. The Panda
    (153 /(kg m^2)) keeps k1 = 2.5; the printed law form, whose linear gain is Lambda3, and an
    arm without effort limits keep the generic observer."""
    arm = plants.robot("ur10")
    lower, upper = np.asarray(arm.position_limits).T
    D = np.asarray(arm.mass_matrix(jnp.asarray(0.5 * (lower + upper))))
    expected = 1000.0 / np.linalg.eigvalsh(np.linalg.inv(D)).max()
    assert expected < 2.5
    for name in ("nnsmc", "nnaoibtsmc"):
        assert controllers.defaults(name, arm)["k1"] == pytest.approx(expected, rel=1e-8)
    panda = controllers.defaults("nnaosmc", plants.robot("panda"))
    assert panda["k1"] == 2.5 and panda["Lambda1"] == panda["Lambda3"] == 1000.0
    np.testing.assert_array_equal(
        controllers.make("nnaosmc", arm, law_form="printed").observer.Lambda3, 200.0)
    assert controllers.defaults("nnaosmc", plants.robot("double_pendulum"))["Lambda1"] == 200.0
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)
    tails = {}
    for label, gains in (("sized", {}), ("k1 2.5", {"k1": 2.5}),
                         ("observer 200", {"Lambda1": 200.0, "Lambda3": 200.0})):
        error = np.asarray(jaxctrl.simulate(scn, controllers.make("nnaosmc", arm, **gains),
                                            save_every=10).error)
        tail = np.sqrt((error[int(0.75 * len(error)):] ** 2).mean(axis=0)).max()
        tails[label] = tail if np.all(np.isfinite(error)) else np.inf
    assert tails["sized"] < 2e-2 and tails["k1 2.5"] > 1.0 and tails["observer 200"] > 0.2, tails


@pytest.mark.slow
@pytest.mark.parametrize("robot, name", [("kinova", "nnaosmc"), ("z1", "nnaoibsmc"),
                                         ("ur3", "nnaobsmc")])
def test_observer_variants_hold_the_step_on_light_wrists(robot, name):
    """With the generic k1 (its k1 s outran the step) these diverged or ran off; with k1 sized
    and the generic observer they sat 0.05-0.22 rad off under the 10 % step; sized, about
    1 cm or less."""
    arm = plants.robot(robot)
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)
    error = np.asarray(jaxctrl.simulate(scn, controllers.make(name, arm),
                                        save_every=round(1e-2 / scn.dt)).error)
    assert np.all(np.isfinite(error))
    assert np.sqrt((error[int(0.75 * len(error)):] ** 2).mean(axis=0)).max() < 2e-2


def test_sized_gains_reject_the_step_where_generic_gains_do_not():
    """The Panda under the 10 % effort step (fingers: 10 N on 15 g): the generic SMCB saturates
    and loses the arm; the sized default tracks (tail RMS < 1e-2 on every joint, `tune.tracking`;
    with the generic slope lambda = 10 it was 0.07 rad) inside the effort limits."""
    arm = plants.robot("panda")
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)
    obj = jaxctrl.tune.objective(scn, "smcb", "lam,K_w,phi", save_every=10)
    g, s = controllers.defaults("smcb", arm, "generic"), controllers.defaults("smcb", arm)
    generic, sized = (jaxctrl.tune.tracking(obj, theta) for theta in
                      ([g["lam"], g["K_w"], g["phi"]], [s["lam"], s["K_w"], s["phi"]]))
    assert max(generic["tail_rms"]) > 0.5 and not generic["tracks"]
    assert sized["tracks"] and max(sized["tail_rms"]) < 1e-2
    assert max(sized["peak_torque"]) < 87.0  # inside the effort limits: never saturated


@pytest.mark.parametrize("name, generic_tail, sized_tail", [("pd", 1.0, 2e-2), ("pid", 0.1, 1e-3)])
def test_sized_computed_torque_holds_the_step(name, generic_tail, sized_tail):
    """PD and PID on the Panda under the 10 % step: the generic gains (K_p = 100, 300) let the
    fingers (10 N on 15 g) and the wrist run off; sized, PD holds them to 1 cm (e = D^-1 d /
    K_p) and PID's integral removes the rest."""
    arm = plants.robot("panda")
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)

    def tail(gains):
        traj = jaxctrl.simulate(scn, controllers.make(name, arm, gains=gains))
        assert int(traj.status) == 0
        error = np.asarray(traj.error)
        return np.sqrt((error[int(0.75 * len(error)):] ** 2).mean(axis=0)).max()

    assert tail("generic") > generic_tail and tail("default") < sized_tail


def test_sized_tsmc_layer_is_an_error():
    """TSMC's nonsingular surface s = e + sig(ed)^a / lambda is an error: in the layer the step
    leaves e = s ~ phi / 2, so its sized layer is K_w / (1000 lambda), and lambda goes to 100.
    With the rates' layer K_w / 1000 (lambda = 10) the Panda sat 0.74 rad off under the step;
    with lambda = 10 and its layer 0.07 rad; sized, 7 mm, at under 3x the torque's total
    variation (measured 2.7x); lambda = 250 chatters (TV 1.2e5, not run here)."""
    arm = plants.robot("panda")
    scn = scenarios.make("joint_tracking", plant=arm, t1=2.0)
    tsmc = controllers.defaults("tsmc", arm)

    def run(lam, phi):
        traj = jaxctrl.simulate(scn, controllers.make("tsmc", arm, lam=lam, phi=phi))
        assert int(traj.status) == 0
        error, tau = np.asarray(traj.error), np.asarray(traj.tau)
        tail = np.sqrt((error[int(0.75 * len(error)):] ** 2).mean(axis=0)).max()
        return tail, np.abs(np.diff(tau, axis=0)).sum()

    sized_tail, sized_tv = run(tsmc["lam"], tsmc["phi"])
    slope_tail, slope_tv = run(10.0, tsmc["K_w"] / (1000.0 * 10.0))
    rate_tail, _ = run(10.0, tsmc["K_w"] / 1000.0)
    assert rate_tail > 0.5 and 0.05 < slope_tail < 0.1 and sized_tail < 1e-2
    assert sized_tv < 3.0 * slope_tv


@pytest.mark.slow
def test_cli_tune_urdf_panda_tracks(tmp_path):
    """The done-when of the any-arm issue: `jaxctrl tune --urdf panda.urdf --controller smcb
    --scenario joint_tracking` (here PSO alone, its default budget) ends with a law whose tail
    RMS error is below 1e-2 on every joint under the 10 % step."""
    path = plants.urdf.robot_path("panda")
    code = main(["tune", "--urdf", path, "--controller", "smcb", "--scenario", "joint_tracking",
                 "--tuner", "pso", "--no-progress", "--out", str(tmp_path)])
    assert code == 0
    result = json.loads((tmp_path / "result.json").read_text())["pso"]
    assert result["tracks"] and max(result["tail_rms"]) < 1e-2
    assert json.loads((tmp_path / "config.json").read_text())["urdf"] == path
