"""The solvers: the unrolled Runge-Kutta stages (fast path "unrolled_stages") equal diffrax's
stage loop, and the choice between them follows the vector field's size and the switch."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import tune
from jaxctrl._solvers import RK4, make_solver
from jaxctrl.fast_paths import FastPaths, rewrite
from jaxctrl.fast_paths.unrolled_erk import UnrolledERK, _tie_to_last_stage
from jaxctrl.simulate import _closed_loop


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


def test_unrolling_follows_the_size_and_the_switch():
    assert isinstance(make_solver("rk4", vector_field_eqns=300), UnrolledERK)
    limit = FastPaths().unroll_max_eqns
    assert isinstance(make_solver("rk4", vector_field_eqns=limit + 1), RK4)
    assert isinstance(make_solver("rk4", vector_field_eqns=10, fast_paths=FastPaths.plain()), RK4)
    assert isinstance(make_solver("rk4_unrolled", vector_field_eqns=10**6), UnrolledERK)
    assert isinstance(make_solver("rk4_erk", vector_field_eqns=1), RK4)
    assert isinstance(make_solver("heun", vector_field_eqns=10**6), diffrax.Heun)
    # the closed-form OTDIRM's closed loop is small; the autodiff-Lagrangian reference is not
    for plant, small in ((jaxctrl.plants.make("otdirm"), True),
                         (jaxctrl.plants.make("otdirm").lagrangian_reference(), False)):
        scn = jaxctrl.scenarios.make("otdirm_ch4", t1=0.01, plant=plant)
        c = jaxctrl.controllers.make("bsmc", jaxctrl.plants.make("otdirm"))
        y0 = (scn.plant.initial_state(scn.q0, scn.qd0), c.init(scn))
        eqns = rewrite(_closed_loop, FastPaths()).equation_count(0.0, y0, (scn, c))
        assert (eqns <= limit) == small


def test_reverse_mode_unrolls_only_small_vector_fields():
    from jaxctrl.simulate import _under_reverse_mode
    seen = {}

    def probe(name):
        def f(x):
            seen[name] = _under_reverse_mode((x, 1.0))
            return x * x
        return f

    x = jnp.asarray(1.5)
    probe("plain")(x)
    jax.jit(probe("jit"))(x)
    jax.vmap(probe("vmap"))(jnp.ones(3))
    jax.jvp(probe("jvp"), (x,), (x,))
    jax.grad(probe("grad"))(x)
    jax.jit(jax.grad(lambda v: jax.vmap(probe("jit grad vmap"))(v).sum()))(jnp.ones(3))
    assert seen == {"plain": False, "jit": False, "vmap": False, "jvp": False, "grad": True,
                    "jit grad vmap": True}
    # the threshold separates the 2-DOF arm's closed loop from an observer-based OTDIRM one
    limit = FastPaths().unroll_max_eqns_reverse
    for scenario, law, small in (("two_link_ch3", "smcb", True), ("otdirm_ch4", "nnaobsmc", False)):
        scn = jaxctrl.scenarios.make(scenario, t1=0.01)
        c = jaxctrl.controllers.make(law, scn.plant)
        y0 = (scn.plant.initial_state(scn.q0, scn.qd0), c.init(scn))
        eqns = rewrite(_closed_loop, FastPaths()).rewritten_equation_count(0.0, y0, (scn, c))
        assert (eqns <= limit) == small, (law, eqns)
