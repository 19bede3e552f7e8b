import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import jaxctrl
import importlib

sim_module = importlib.import_module("jaxctrl.simulate")
from jaxctrl.disturbances import SinusoidalDisturbance

DIST = SinusoidalDisturbance([100.0, 50.0], omega=5.0)


@pytest.fixture(scope="module")
def smooth_scenario():
    """two_link_ch3 with a smooth disturbance (no step), 1 s."""
    return jaxctrl.scenarios.make("two_link_ch3", t1=1.0, disturbance=DIST)


@pytest.fixture(scope="module")
def pid(smooth_scenario):
    return jaxctrl.controllers.make("pid", smooth_scenario.plant)


def _numpy_closed_loop(t, y, Kp, Ki, Kd, limit=np.inf):
    """Independent NumPy closed loop: the (3.24) arm, computed-torque PID clipped to +-limit
    (the actuator's saturation), DIST."""
    m1 = m2 = 10.0; L1 = L2 = 0.5; g = 9.8
    q, qd, z = y[0:2], y[2:4], y[4:6]
    def model(q, qd):
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        D = np.array([[(m1 / 3 + m2) * L1**2 + m2 * L2**2 / 3 + m2 * L1 * L2 * c2,
                       m2 * (L2**2 / 3 + 0.5 * L1 * L2 * c2)],
                      [m2 * (L2**2 / 3 + 0.5 * L1 * L2 * c2), m2 * L2**2 / 3]])
        h = m2 * L1 * L2 * s2
        cor = np.array([(-h * qd[0] - 0.5 * h * qd[1]) * qd[1], 0.5 * h * qd[0] ** 2])
        G = np.array([((0.5 * m1 + m2) * L1 * np.cos(q[0]) + 0.5 * m2 * L2 * np.cos(q[0] + q[1])) * g,
                      0.5 * m2 * L2 * np.cos(q[0] + q[1]) * g])
        return D, cor, G
    qr = np.array([np.sin(t), np.cos(t)])
    qdr = np.array([np.cos(t), -np.sin(t)])
    qddr = np.array([-np.sin(t), -np.cos(t)])
    D, cor, G = model(q, qd)
    e, ed = qr - q, qdr - qd
    tau = np.clip(D @ (qddr + Kp * e + Ki * z + Kd * ed) + cor + G, -limit, limit)
    tau_d = np.array([100.0, 50.0]) * np.sin(5 * t)
    qdd = np.linalg.solve(D, tau + tau_d - cor - G)
    return np.concatenate([qd, qdd, e])


def _scipy_reference(scn, ctrl, ts, limit=np.inf):
    y0 = np.concatenate([np.asarray(scn.q0), np.asarray(scn.qd0), np.zeros(2)])
    args = (*(np.asarray(x) for x in (ctrl.Kp, ctrl.Ki, ctrl.Kd)), limit)
    sol = scipy.integrate.solve_ivp(_numpy_closed_loop, (0.0, float(ts[-1])), y0, method="DOP853",
                                    t_eval=np.asarray(ts), rtol=1e-12, atol=1e-12, args=args)
    assert sol.success
    return sol.y.T


def test_simulate_shapes_and_outputs(smooth_scenario, pid):
    traj = jaxctrl.simulate(smooth_scenario, pid)
    T = smooth_scenario.n_steps + 1
    assert traj.ts.shape == (T,)
    for name in ("q", "qd", "q_ref", "qd_ref", "tau", "tau_d"):
        assert getattr(traj, name).shape == (T, 2), name
    assert traj.outputs["integral_error"].shape == (T, 2)
    assert int(traj.status) == 0 and bool(traj.ok)
    np.testing.assert_allclose(traj.ts[-1], 1.0)
    # tau excludes the disturbance, tau_d is the disturbance
    np.testing.assert_allclose(traj.tau_d[:, 0], 100 * np.sin(5 * np.asarray(traj.ts)), atol=1e-12)


@pytest.mark.parametrize("solver,save_every,tol", [("dopri8", 10, 1e-9), ("rk4", 10, 1e-6)])
def test_simulate_agrees_with_scipy_solve_ivp(smooth_scenario, pid, solver, save_every, tol):
    traj = jaxctrl.simulate(smooth_scenario, pid, solver=solver, save_every=save_every,
                            rtol=1e-12, atol=1e-12)
    ref = _scipy_reference(smooth_scenario, pid, traj.ts)
    np.testing.assert_allclose(traj.q, ref[:, 0:2], atol=tol, rtol=0)
    np.testing.assert_allclose(traj.qd, ref[:, 2:4], atol=100 * tol, rtol=0)
    np.testing.assert_allclose(traj.controller_state, ref[:, 4:6], atol=tol, rtol=0)


def test_a_torque_limit_alone_saturates_the_continuous_loop_as_scipy_does(smooth_scenario, pid):
    """`torque_limit` without digital options: the actuator's clip at every solver stage
    (`jaxctrl.saturation`), against the clipped NumPy loop; an adaptive solver takes it too."""
    limit = np.array([100.0, 35.0])  # below the unsaturated loop's peaks: the clip acts
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, disturbance=DIST, torque_limit=limit)
    assert scn.sampling.saturation_only
    free = jaxctrl.simulate(smooth_scenario, pid, save_every=10)
    assert np.all(np.abs(np.asarray(free.tau)).max(axis=0) > 1.4 * limit)
    traj = jaxctrl.simulate(scn, pid, solver="dopri5", save_every=10, rtol=1e-10, atol=1e-10)
    assert np.all(np.abs(np.asarray(traj.tau)) <= limit + 1e-12)
    assert np.any(np.abs(np.asarray(traj.tau)) >= limit - 1e-9)
    ref = _scipy_reference(scn, pid, traj.ts, limit)
    np.testing.assert_allclose(traj.q, ref[:, 0:2], atol=1e-6, rtol=0)
    huge = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, disturbance=DIST, torque_limit=1e9)
    np.testing.assert_allclose(jaxctrl.simulate(huge, pid, save_every=10).q, free.q, atol=1e-13, rtol=0)


@pytest.mark.slow
def test_rk4_converges_across_the_clip_and_jit_vmap_grad_see_it(pid):
    limit = np.array([100.0, 35.0])
    ts = np.linspace(0.0, 1.0, 101)
    ref = _scipy_reference(LIMITED, pid, ts, limit)
    # RK4 across the clip's kinks: second order, 1e-3 rad at dt = 1e-3 s, 1e-5 at dt / 10
    gaps = []
    for dt in (1e-3, 1e-4):
        fixed = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, dt=dt, disturbance=DIST, torque_limit=limit)
        q = jaxctrl.simulate(fixed, pid, save_every=round(1e-2 / dt)).q
        gaps.append(np.abs(np.asarray(q) - ref[:, 0:2]).max())
    assert gaps[0] < 3e-3 and gaps[1] < 0.03 * gaps[0], gaps

    def cost(limit, kp):
        scn = eqx.tree_at(lambda s: s.sampling.torque_limit, LIMITED, limit)
        c = eqx.tree_at(lambda c: c.Kp, pid, jnp.full(2, kp))
        traj = jaxctrl.simulate(scn, c, save_every=10)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))

    j = jax.jit(cost)
    batch = jax.vmap(j, in_axes=(0, None))(jnp.array([[100.0, 35.0], [300.0, 100.0]]), 100.0)
    np.testing.assert_allclose(batch[0], j(jnp.array([100.0, 35.0]), 100.0), rtol=1e-10)
    assert batch[0] > batch[1]  # a tighter limit tracks worse
    g = jax.grad(j, argnums=(0, 1))(jnp.array([100.0, 35.0]), 100.0)
    h = 1e-2
    lim = jnp.array([100.0, 35.0])
    fd = (j(lim.at[0].add(h), 100.0) - j(lim.at[0].add(-h), 100.0)) / (2 * h)
    np.testing.assert_allclose(g[0][0], fd, rtol=1e-3)
    fd = (j(lim, 100.0 + h) - j(lim, 100.0 - h)) / (2 * h)
    np.testing.assert_allclose(g[1], fd, rtol=1e-3)


LIMITED = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, disturbance=DIST, torque_limit=[100.0, 35.0])


def test_scan_engine_equals_diffeqsolve(smooth_scenario, pid):
    a = jaxctrl.simulate(smooth_scenario, pid, save_every=5)
    b = jaxctrl.simulate(smooth_scenario, pid, save_every=5, engine="diffeqsolve")
    np.testing.assert_allclose(a.q, b.q, atol=1e-12, rtol=0)
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-8, rtol=1e-12)


def test_pid_error_follows_closed_form_linear_dynamics():
    """Computed torque on the exact model: e''' + Kd e'' + Kp e' + Ki e = 0 per joint."""
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=2.0, dt=2e-4, disturbance=None, q0=[0.2, 0.7])
    gains = dict(Kp=[300.0, 200.0], Ki=[1000.0, 400.0], Kd=[30.0, 25.0])
    ctrl = jaxctrl.controllers.make("pid", scn.plant, **gains)
    traj = jaxctrl.simulate(scn, ctrl, save_every=10)
    ts = np.asarray(traj.ts)
    e_num = np.asarray(traj.error)
    iste_closed = []
    for j in range(2):
        kp, ki, kd = gains["Kp"][j], gains["Ki"][j], gains["Kd"][j]
        # state [z, e, e'] with z = int e; e'' = -Kd e' - Kp e - Ki z
        A = np.array([[0, 1, 0], [0, 0, 1], [-ki, -kp, -kd]])
        x0 = np.array([0.0, [0.0, 1.0][j] - [0.2, 0.7][j], 0.0])
        e_closed = np.array([(scipy.linalg.expm(A * t) @ x0)[1] for t in ts])
        np.testing.assert_allclose(e_num[:, j], e_closed, atol=1e-8)
        f = lambda t: t * (scipy.linalg.expm(A * t) @ x0)[1] ** 2
        iste_closed.append(scipy.integrate.quad(f, 0, 2.0, limit=200, epsabs=1e-14)[0])
    iste = np.asarray(jaxctrl.metrics.iste(traj.ts, traj.error))
    np.testing.assert_allclose(iste, iste_closed, rtol=1e-4)


def test_pid_tracks_two_link_ch3_with_known_disturbance():
    """The thesis's (2.1) cancels the known tau_d: the 800 N m step is then rejected exactly."""
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=3.0)
    ctrl = jaxctrl.controllers.make("pid", scn.plant, gains="thesis",
                                    disturbance_feedforward=scn.disturbance)
    traj = jaxctrl.simulate(scn, ctrl, save_every=10)
    assert float(jnp.max(jnp.abs(traj.error))) < 1e-8
    # without the feedforward, the thesis's gains leave a large error after the step at 1 s
    plain = jaxctrl.simulate(scn, jaxctrl.controllers.make("pid", scn.plant, gains="thesis"),
                             save_every=10)
    before = np.asarray(plain.ts) < 1.0
    assert float(jnp.max(jnp.abs(plain.error[before]))) < 1e-8
    assert float(jnp.max(jnp.abs(plain.error))) > 0.1


def _iste_of_gains(scn):
    def cost(kp, ki, kd):
        ctrl = jaxctrl.controllers.PID(model=scn.plant, Kp=kp, Ki=ki, Kd=kd)
        traj = jaxctrl.simulate(scn, ctrl, save_every=10)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))
    return cost


def test_vmap_over_gain_sets_equals_single_runs():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.5, q0=[0.1, 0.8], disturbance=DIST)
    key = jax.random.key(1)
    kp, ki, kd = (jax.random.uniform(k, (8, 2), minval=lo, maxval=hi) for k, lo, hi in
                  zip(jax.random.split(key, 3), (50, 10, 10), (500, 300, 60)))
    cost = jax.jit(_iste_of_gains(scn))
    batch = jax.vmap(cost)(kp, ki, kd)
    single = jnp.stack([cost(kp[i], ki[i], kd[i]) for i in range(8)])
    np.testing.assert_allclose(batch, single, rtol=1e-12)
    assert len(set(np.round(np.asarray(batch), 12))) == 8


def test_grad_of_iste_matches_central_differences():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.5, q0=[0.1, 0.8], disturbance=DIST)
    cost = _iste_of_gains(scn)
    x0 = (jnp.array([200.0, 150.0]), jnp.array([100.0, 80.0]), jnp.array([30.0, 25.0]))
    grads = jax.jit(jax.grad(cost, argnums=(0, 1, 2)))(*x0)
    f = jax.jit(cost)
    for arg in range(3):
        for j in range(2):
            h = 1e-3 * float(x0[arg][j])
            plus = [x.copy() for x in x0]; minus = [x.copy() for x in x0]
            plus[arg] = plus[arg].at[j].add(h); minus[arg] = minus[arg].at[j].add(-h)
            fd = (f(*plus) - f(*minus)) / (2 * h)
            np.testing.assert_allclose(grads[arg][j], fd, rtol=1e-5)
        assert np.all(np.isfinite(grads[arg]))


def test_second_call_does_not_recompile(smooth_scenario, pid):
    jaxctrl.simulate(smooth_scenario, pid, save_every=4)
    before = sim_module._simulate.cache_size()
    other = jaxctrl.controllers.make("pid", smooth_scenario.plant, Kp=123.0, Ki=45.0, Kd=67.0)
    traj = jaxctrl.simulate(smooth_scenario, other, save_every=4)
    traj.q.block_until_ready()
    assert sim_module._simulate.cache_size() == before


def test_vmap_over_perturbed_plants(smooth_scenario, pid):
    keys = jax.random.split(jax.random.key(0), 4)
    def run(k):
        plant = jaxctrl.disturbances.perturb_parameters(smooth_scenario.plant, k, 0.1)
        scn = jaxctrl.Scenario(plant=plant, reference=smooth_scenario.reference,
                               disturbance=smooth_scenario.disturbance, q0=smooth_scenario.q0,
                               qd0=smooth_scenario.qd0, t1=smooth_scenario.t1, dt=smooth_scenario.dt)
        return jaxctrl.simulate(scn, pid, save_every=10).q[-1]
    finals = jax.vmap(run)(keys)
    assert finals.shape == (4, 2)
    assert float(jnp.std(finals[:, 1])) > 0  # the plants differ, the nominal controller does not


def test_float32_selectable(smooth_scenario, pid):
    t32 = jaxctrl.simulate(smooth_scenario, pid, dtype=jnp.float32, save_every=10)
    t64 = jaxctrl.simulate(smooth_scenario, pid, save_every=10)
    assert t32.q.dtype == jnp.float32 and t64.q.dtype == jnp.float64
    np.testing.assert_allclose(t32.q, t64.q, atol=1e-4)


def test_failures_are_reported_not_raised():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, dt=0.05, disturbance=None)
    ctrl = jaxctrl.controllers.make("pid", scn.plant, Kd=[2000.0, 2000.0])  # RK4 unstable at dt
    traj = jaxctrl.simulate(scn, ctrl)
    assert int(traj.status) == sim_module.STATUS_NONFINITE and not bool(traj.ok)
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=1.0, disturbance=None)
    traj = jaxctrl.simulate(scn, jaxctrl.controllers.make("pid", scn.plant), solver="tsit5",
                            max_steps=5)
    assert int(traj.status) == sim_module.STATUS_SOLVER_FAILED


def test_simulate_validation_errors(smooth_scenario, pid):
    with pytest.raises(ValueError, match="'solver'"):
        jaxctrl.simulate(smooth_scenario, pid, solver="rk45")
    with pytest.raises(ValueError, match="'save_every'"):
        jaxctrl.simulate(smooth_scenario, pid, save_every=3)
    with pytest.raises(ValueError, match="'save_every'"):
        jaxctrl.simulate(smooth_scenario, pid, save_every=0)
    with pytest.raises(ValueError, match="'rtol'"):
        jaxctrl.simulate(smooth_scenario, pid, rtol=-1.0)
    with pytest.raises(ValueError, match="3 joints"):
        jaxctrl.simulate(smooth_scenario, jaxctrl.controllers.make("pid", jaxctrl.plants.make("otdirm")))
    with pytest.raises(ValueError, match="'scenario'"):
        jaxctrl.simulate("two_link_ch3", pid)
    with pytest.raises(ValueError, match="'dtype'"):
        jaxctrl.simulate(smooth_scenario, pid, dtype=jnp.int32)
