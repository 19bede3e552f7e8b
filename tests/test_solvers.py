"""The solvers: the unrolled Runge-Kutta stages (fast path "unrolled_stages") equal diffrax's
stage loop, the choice between them follows the switch and the name, and diffrax's own solver
and step-size controller objects are taken as they are."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import tune
from jaxctrl._solvers import RK4, make_solver
from jaxctrl.fast_paths import FastPaths
from jaxctrl.fast_paths.unrolled_erk import UnrolledERK, _tie_to_last_stage


@pytest.fixture(scope="module")
def pid_case():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.5)
    return scn, jaxctrl.controllers.make("pid", scn.plant)


@pytest.mark.parametrize("engine", ["scan", "diffeqsolve"])
def test_unrolled_rk4_equals_diffrax_erk(pid_case, engine):
    # PID: a smooth closed loop, where rounding differences do not grow (the sliding-mode
    # laws' boundary layers amplify them, so two correct RK4s part at ~1e-6 there)
    scn, ctrl = pid_case
    fast = jaxctrl.simulate(scn, ctrl, solver="rk4", engine=engine, save_every=10)
    loop = jaxctrl.simulate(scn, ctrl, solver="rk4_erk", engine=engine, save_every=10)
    assert int(fast.status) == 0 and int(loop.status) == 0
    np.testing.assert_allclose(fast.q, loop.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.tau, loop.tau, rtol=1e-10, atol=1e-8)


def test_unrolled_heun_equals_diffrax_heun():
    # a linear ODE: any difference is the stage arithmetic, not the dynamics
    term = diffrax.ODETerm(lambda t, y, args: jnp.array([[0.0, 1.0], [-4.0, -0.3]]) @ y + jnp.sin(t))
    y0 = jnp.array([1.0, 0.0])
    ours, theirs = make_solver("heun"), diffrax.Heun()
    assert isinstance(ours, UnrolledERK)
    outs = [diffrax.diffeqsolve(term, s, 0.0, 2.0, 0.01, y0, saveat=diffrax.SaveAt(t1=True)).ys
            for s in (ours, theirs)]
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-14, atol=1e-15)


def test_unrolled_rk4_is_fourth_order():
    term = diffrax.ODETerm(lambda t, y, args: -y)
    errors = []
    for h in (0.1, 0.05):
        y1 = diffrax.diffeqsolve(term, make_solver("rk4"), 0.0, 1.0, h, jnp.array(1.0),
                                 saveat=diffrax.SaveAt(t1=True)).ys[0]
        errors.append(abs(float(y1) - np.exp(-1.0)))
    assert 14.0 < errors[0] / errors[1] < 18.0  # 2^4 = 16


def test_unrolled_step_is_tied_to_its_last_stage_without_changing_values():
    y1 = (jnp.array([1.0, -2.0]), jnp.array([0.5, 4.0]), jnp.array([3.0]))
    finite = (jnp.array([5.0, -7.0]), jnp.array([1e300, 2.0]), jnp.array([9.0]))
    for a, b in zip(_tie_to_last_stage(y1, finite), y1):
        np.testing.assert_array_equal(a, b)  # bit for bit
    blown = (jnp.array([jnp.inf, 1.0]), jnp.array([0.0, 0.0]), jnp.array([1.0]))
    tied = _tie_to_last_stage(y1, blown)
    assert not np.isfinite(tied[0][0]) and not np.isfinite(tied[1][0])  # the aligned entries
    np.testing.assert_array_equal(tied[1][1], y1[1][1])
    np.testing.assert_array_equal(tied[2], y1[2])  # no same-shaped stage leaf: untouched
    assert make_solver("rk4").tie_last_stage
    assert not make_solver("rk4", fast_paths=FastPaths(tie_last_stage=False)).tie_last_stage


@pytest.mark.slow  # moved out of the default suite's 15 minutes
def test_unrolled_rk4_forward_and_reverse_mode_agree():
    # a start off the reference: the cost (and its gradient) is far above rounding
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.5, q0=[0.2, 1.0])
    obj = tune.objective(scn, "pid", ["Kp", "Kd"], save_every=10)  # smooth: see above
    z = obj.z0 + 0.05
    reverse = jax.grad(obj.search_cost)(z)
    forward = jax.jacfwd(obj.search_cost)(z)  # no autodiff="forward" needed: no stage loop
    np.testing.assert_allclose(forward, reverse, rtol=1e-8)


def test_unrolling_follows_the_switch_and_the_name():
    assert isinstance(make_solver("rk4"), UnrolledERK)
    assert isinstance(make_solver("rk4", fast_paths=FastPaths.plain()), RK4)
    assert isinstance(make_solver("rk4", fast_paths=FastPaths(unrolled_stages=False)), RK4)
    assert isinstance(make_solver("rk4_unrolled", fast_paths=FastPaths.plain()), UnrolledERK)
    assert isinstance(make_solver("rk4_erk"), RK4)
    assert isinstance(make_solver("heun", fast_paths=FastPaths.plain()), diffrax.Heun)
    heun = diffrax.Heun()
    assert make_solver(heun) is heun  # a solver object is used as it is


def test_a_diffrax_solver_object_gives_the_numbers_of_its_name(pid_case):
    scn, ctrl = pid_case
    by_name = jaxctrl.simulate(scn, ctrl, solver="heun", save_every=10, fast_paths=False)
    by_object = jaxctrl.simulate(scn, ctrl, solver=diffrax.Heun(), save_every=10, fast_paths=False)
    np.testing.assert_array_equal(by_object.q, by_name.q)
    # with the fast paths the kernels' arithmetic differs from the plain one only by rounding
    fast = jaxctrl.simulate(scn, ctrl, solver=diffrax.Heun(), save_every=10)
    np.testing.assert_allclose(fast.q, by_name.q, rtol=1e-13, atol=1e-15)
    # a solver no name reaches, through diffeqsolve at the scenario's dt
    ssprk3 = jaxctrl.simulate(scn, ctrl, solver=diffrax.SSPRK3() if hasattr(diffrax, "SSPRK3")
                              else diffrax.Bosh3(), engine="diffeqsolve", save_every=10)
    assert int(ssprk3.status) == 0
    np.testing.assert_allclose(ssprk3.q, by_name.q, atol=1e-6)
    with pytest.raises(ValueError, match="'solver'"):
        jaxctrl.simulate(scn, ctrl, solver=3)


def test_a_stepsize_controller_makes_the_solve_adaptive(pid_case):
    scn, ctrl = pid_case
    pid = diffrax.PIDController(rtol=1e-9, atol=1e-11)
    adaptive = jaxctrl.simulate(scn, ctrl, solver=diffrax.Tsit5(), stepsize_controller=pid,
                                save_every=10)
    named = jaxctrl.simulate(scn, ctrl, solver="tsit5", rtol=1e-9, atol=1e-11, save_every=10)
    assert int(adaptive.status) == 0
    np.testing.assert_allclose(adaptive.q, named.q, rtol=0, atol=1e-12)
    fixed = jaxctrl.simulate(scn, ctrl, save_every=10)
    np.testing.assert_allclose(adaptive.q, fixed.q, atol=1e-8)
    with pytest.raises(ValueError, match="stepsize_controller"):
        jaxctrl.simulate(scn, ctrl, stepsize_controller="pid")
