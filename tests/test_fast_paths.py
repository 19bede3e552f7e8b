"""The fast paths of the rollout: vectorisable trig, written-out products, unrolled RK stages,
the unbatched single-scenario objective. Each must give the numbers of the plain version."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import _trig, tune
from jaxctrl._linalg import matvec, stack
from jaxctrl._solvers import UnrolledERK, make_solver


def _ulps(got, ref, dtype):
    ulp = np.spacing(np.abs(ref).astype(dtype)).astype(np.float64)
    return np.abs(got.astype(np.float64) - ref) / ulp


@pytest.mark.parametrize("dtype,limit,max_ulp", [(np.float64, 1e5, 2.0), (np.float32, 1e3, 2.0)])
def test_trig_matches_numpy(dtype, limit, max_ulp):
    rng = np.random.default_rng(0)
    x = np.concatenate([np.linspace(-10, 10, 200_001), rng.uniform(-limit, limit, 200_000),
                        np.pi / 4 * np.arange(-40, 41)]).astype(dtype)
    s, c = (np.asarray(v) for v in jax.jit(_trig.sincos)(jnp.asarray(x)))
    assert s.dtype == dtype and c.dtype == dtype
    exact = x.astype(np.float64)
    for got, ref in ((s, np.sin(exact)), (c, np.cos(exact))):
        away_from_zero = np.abs(ref) > 1e-3
        assert _ulps(got, ref, dtype)[away_from_zero].max() <= max_ulp
        # near the zeros the absolute error is what the argument's own rounding allows
        assert np.abs(got.astype(np.float64) - ref).max() <= 4 * np.finfo(dtype).eps
    # sin, cos alone fuse differently (contracted multiply-adds): equal to within an ulp
    eps = np.finfo(dtype).eps
    np.testing.assert_allclose(np.asarray(_trig.sin(jnp.asarray(x))), s, rtol=eps, atol=eps / 2)
    np.testing.assert_allclose(np.asarray(_trig.cos(jnp.asarray(x))), c, rtol=eps, atol=eps / 2)


def test_trig_derivatives_are_exact_to_any_order():
    x = jnp.linspace(-7.0, 7.0, 101)
    d_sin = jax.vmap(jax.grad(_trig.sin))(x)
    d_cos = jax.vmap(jax.grad(_trig.cos))(x)
    dd_sin = jax.vmap(jax.grad(jax.grad(_trig.sin)))(x)
    np.testing.assert_allclose(d_sin, np.cos(x), rtol=0, atol=3e-16)
    np.testing.assert_allclose(d_cos, -np.sin(x), rtol=0, atol=3e-16)
    np.testing.assert_allclose(dd_sin, -np.sin(x), rtol=0, atol=3e-16)
    _, tangent = jax.jvp(_trig.sincos, (x,), (jnp.ones_like(x),))
    np.testing.assert_allclose(tangent[0], np.cos(x), atol=3e-16)
    np.testing.assert_allclose(tangent[1], -np.sin(x), atol=3e-16)


@pytest.mark.parametrize("shape", [(2, 2), (3, 3), (2, 4), (7, 5)])
def test_matvec_equals_matmul(shape):
    rng = np.random.default_rng(1)
    a, x = rng.normal(size=shape), rng.normal(size=shape[1])
    np.testing.assert_allclose(matvec(jnp.asarray(a), jnp.asarray(x)), a @ x, rtol=1e-14)
    batched = jax.vmap(matvec)(jnp.asarray(np.stack([a, 2 * a])), jnp.asarray(np.stack([x, x])))
    np.testing.assert_allclose(batched, np.stack([a @ x, 2 * a @ x]), rtol=1e-14)


def test_stack_equals_jnp_stack_and_keeps_the_batch_axis_first():
    rng = np.random.default_rng(3)
    a, b, c = (jnp.asarray(rng.normal(size=(5,))) for _ in range(3))
    np.testing.assert_array_equal(stack([a, b, c]), jnp.stack([a, b, c]))
    nested = lambda x, y: stack([stack([x, y]), stack([y, x])])  # noqa: E731
    np.testing.assert_array_equal(jax.vmap(nested)(a, b),
                                  jax.vmap(lambda x, y: jnp.stack([jnp.stack([x, y]),
                                                                   jnp.stack([y, x])]))(a, b))
    # under vmap, jnp.stack builds (2, N) and transposes; stack builds (N, 2) directly
    prims = [e.primitive.name for e in jax.make_jaxpr(jax.vmap(lambda x, y: stack([x, y])))(a, b).eqns]
    assert "transpose" not in prims and "stack" not in prims


def _primitives(jaxpr):
    for e in jaxpr.eqns:
        for key in ("jaxpr", "call_jaxpr"):
            if key in e.params:
                sub = e.params[key]
                yield from _primitives(getattr(sub, "jaxpr", sub))
        yield e.primitive.name


@pytest.mark.parametrize("law", ["pid", "pidsmcb", "smcb"])
def test_vmapped_two_link_loop_has_no_transposes(law):
    """The swarm's batch axis stays first through the 2-DOF closed loop (mixed batch layouts
    made XLA transpose inside the fused step: 12-14 % of the rollout's time at 4096
    particles on the development machine)."""
    from jaxctrl.simulate import _closed_loop

    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.01)
    c = jaxctrl.controllers.make(law, scn.plant)
    y0 = (scn.plant.initial_state(scn.q0, scn.qd0), c.init(scn))
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (8,) + x.shape), y0)
    jaxpr = jax.make_jaxpr(jax.vmap(lambda y: _closed_loop(0.1, y, (scn, c))))(batch).jaxpr
    prims = list(_primitives(jaxpr))
    assert "transpose" not in prims and "stack" not in prims


@pytest.fixture(scope="module")
def pidsmcb_case():
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.5)
    return scn, jaxctrl.controllers.make("pidsmcb", scn.plant)


@pytest.mark.parametrize("engine", ["scan", "diffeqsolve"])
def test_unrolled_rk4_equals_diffrax_erk(pidsmcb_case, engine):
    # PID: a smooth closed loop, where rounding differences do not grow (the sliding-mode
    # laws' boundary layers amplify them, so two correct RK4s part at ~1e-6 there)
    scn, _ = pidsmcb_case
    ctrl = jaxctrl.controllers.make("pid", scn.plant)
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
    from jaxctrl._solvers import _tie_to_last_stage

    y1 = (jnp.array([1.0, -2.0]), jnp.array([0.5, 4.0]), jnp.array([3.0]))
    finite = (jnp.array([5.0, -7.0]), jnp.array([1e300, 2.0]), jnp.array([9.0]))
    for a, b in zip(_tie_to_last_stage(y1, finite), y1):
        np.testing.assert_array_equal(a, b)  # bit for bit
    blown = (jnp.array([jnp.inf, 1.0]), jnp.array([0.0, 0.0]), jnp.array([1.0]))
    tied = _tie_to_last_stage(y1, blown)
    assert not np.isfinite(tied[0][0]) and not np.isfinite(tied[1][0])  # the aligned entries
    np.testing.assert_array_equal(tied[1][1], y1[1][1])
    np.testing.assert_array_equal(tied[2], y1[2])  # no same-shaped stage leaf: untouched


def test_unrolled_rk4_forward_and_reverse_mode_agree(pidsmcb_case):
    scn, _ = pidsmcb_case
    obj = tune.objective(scn, "pid", ["Kp", "Kd"], save_every=10)  # smooth: see above
    z = obj.z0 + 0.05
    reverse = jax.grad(obj.search_cost)(z)
    forward = jax.jacfwd(obj.search_cost)(z)  # no autodiff="forward" needed: no stage loop
    np.testing.assert_allclose(forward, reverse, rtol=1e-8)


def test_single_scenario_objective_equals_the_batched_path(pidsmcb_case):
    scn, _ = pidsmcb_case
    one = tune.objective(scn, "pidsmcb", ["Kp", "K_w"], disturbance_levels=[10.0])
    two = tune.objective(scn, "pidsmcb", ["Kp", "K_w"], disturbance_levels=[10.0, 10.0])
    assert one.n_scenarios == 1 and two.n_scenarios == 2
    theta = np.asarray(one.decode(one.z0)) * np.array([1.3, 0.7])
    np.testing.assert_allclose(float(one(theta)), float(two(theta)), rtol=1e-13)


def test_batch_evaluation_with_constant_objective_equals_single_calls(pidsmcb_case):
    scn, _ = pidsmcb_case
    obj = tune.objective(scn, "pid", ["Kp", "Kd"])  # smooth: rounding does not grow
    # 6 rows: evaluated as 8 on one device (padded to whole vectors, see batch._padded_rows)
    theta = np.asarray(obj.decode(obj.z0))[None] * np.array(
        [[1.0, 1.0], [1.5, 0.5], [0.5, 2.0], [1.2, 1.1], [0.8, 0.9], [2.0, 1.5]])
    batch = np.asarray(tune.evaluate(obj, theta, devices=1))
    assert batch.shape == (6,)
    single = np.array([float(obj(t)) for t in theta])
    np.testing.assert_allclose(batch, single, rtol=1e-12)
    # another objective with the same shapes but other values gets its own compiled loop
    moved = jaxctrl.scenarios.make("two_link_ch3", t1=0.5, q0=[0.2, 1.0])
    other = tune.objective(moved, "pid", ["Kp", "Kd"])
    assert not np.allclose(np.asarray(tune.evaluate(other, theta)), batch)


def test_padded_rows_fill_whole_vectors_per_device():
    from jaxctrl.tune.batch import _padded_rows

    assert [_padded_rows(n, 1, True) for n in (1, 3, 4, 7, 8, 9, 12, 15, 16)] == [
        1, 3, 8, 8, 8, 9, 16, 16, 16]
    assert _padded_rows(30, 2, True) == 32 and _padded_rows(18, 2, True) == 18
    assert _padded_rows(5, 4, True) == 8  # a multiple of the device count first
    assert _padded_rows(30, 2, False) == 30  # gradients: not padded
    # more than one chunk per device: whole chunks of whole vectors, as even as possible
    assert _padded_rows(4096, 2, True) == 4096 and _padded_rows(16384, 2, True) == 16384
    assert _padded_rows(2049, 1, True) == 2 * 1032 and _padded_rows(8193, 1, True) == 5 * 1640
    assert _padded_rows(4097, 1, False) == 4097


def test_chunked_batch_evaluation_equals_single_calls(pidsmcb_case, monkeypatch):
    from jaxctrl.tune import batch as batch_module

    monkeypatch.setattr(batch_module, "_CHUNK_ROWS", 8)  # 20 rows: 3 chunks of 8
    assert batch_module._padded_rows(20, 1, True) == 24
    scn, _ = pidsmcb_case
    obj = tune.objective(scn, "pid", ["Kp", "Kd"], bounds=[(300.0, 900.0), (40.0, 130.0)])
    theta = np.stack(np.meshgrid(np.linspace(300, 900, 5), np.linspace(40, 130, 4)), -1).reshape(-1, 2)
    chunked = np.asarray(tune.evaluate(obj, theta, devices=1))
    single = np.array([float(obj(t)) for t in theta[[0, 7, 13, 19]]])
    np.testing.assert_allclose(chunked[[0, 7, 13, 19]], single, rtol=1e-12)
    assert len(np.unique(chunked)) == 20  # every row its own rollout, in order


def test_unrolling_is_chosen_for_small_vector_fields_only():
    from jaxctrl._solvers import RK4, UNROLL_MAX_EQNS

    assert isinstance(make_solver("rk4", vector_field_eqns=300), UnrolledERK)
    assert isinstance(make_solver("rk4", vector_field_eqns=UNROLL_MAX_EQNS + 1), RK4)
    assert isinstance(make_solver("rk4_unrolled", vector_field_eqns=10**6), UnrolledERK)
    assert isinstance(make_solver("rk4_erk", vector_field_eqns=1), RK4)
    assert isinstance(make_solver("heun", vector_field_eqns=10**6), diffrax.Heun)
    # the 2-DOF arm's closed loop is small, the autodiff-Lagrangian OTDIRM's is not
    from jaxctrl.simulate import _closed_loop, _closed_loop_traced_once, _equation_count

    for name, ctrl, small in (("two_link_ch3", "pidsmcb", True), ("otdirm_ch4", "bsmc", False)):
        scn = jaxctrl.scenarios.make(name, t1=0.01)
        c = jaxctrl.controllers.make(ctrl, scn.plant)
        y0 = (scn.plant.initial_state(scn.q0, scn.qd0), c.init(scn))
        eqns = len(jax.make_jaxpr(lambda t, y: _closed_loop(t, y, (scn, c)))(0.0, y0).jaxpr.eqns)
        assert (eqns <= UNROLL_MAX_EQNS) == small
        # simulate's probe counts through the jit of the traced-once closed loop
        once = jax.make_jaxpr(lambda t, y: _closed_loop_traced_once(t, y, (scn, c)))(0.0, y0)
        assert len(once.jaxpr.eqns) == 1 and _equation_count(once.jaxpr) == eqns


def test_compiler_options_on_cpu_and_switch_off(monkeypatch):
    from jaxctrl._compile import tree_float_dtype

    options = jaxctrl.compiler_options(jnp.float64)
    assert options["xla_cpu_use_fusion_emitters"] is False
    assert "xla_cpu_use_fusion_emitters" not in jaxctrl.compiler_options(jnp.float32)
    assert tree_float_dtype((jnp.zeros(2, jnp.float32), jnp.zeros(1))) == jnp.float64
    assert tree_float_dtype((jnp.zeros(2, jnp.float32), 3)) == jnp.float32
    monkeypatch.setenv("JAXCTRL_XLA_OPTIONS", "0")
    assert jaxctrl.compiler_options() is None


def test_setup_options_give_the_same_first_state(monkeypatch):
    from jaxctrl._compile import setup_options
    from jaxctrl.tune._base import Box
    from jaxctrl.tune.run import _start

    assert setup_options() == {"xla_backend_optimization_level": 1}
    box = Box(lo=jnp.zeros(3), hi=jnp.ones(3), z0=jnp.full(3, 0.5))
    fast = _start(tune.PSO(n_particles=7), box, jax.random.key(4))
    monkeypatch.setenv("JAXCTRL_XLA_OPTIONS", "0")
    assert setup_options() is None
    full = _start(tune.PSO(n_particles=7), box, jax.random.key(4))
    for a, b in zip(jax.tree_util.tree_leaves(fast[0]), jax.tree_util.tree_leaves(full[0])):
        np.testing.assert_array_equal(a, b)


def test_simulate_with_and_without_compiler_options_agree(monkeypatch):
    # same law, same steps: only code generation differs, so only rounding may
    scn = jaxctrl.scenarios.make("two_link_ch3", t1=0.3)
    ctrl = jaxctrl.controllers.make("pid", scn.plant)
    tuned = jaxctrl.simulate(scn, ctrl)
    monkeypatch.setenv("JAXCTRL_XLA_OPTIONS", "0")
    default = jaxctrl.simulate(scn, ctrl)
    np.testing.assert_allclose(np.asarray(tuned.q), np.asarray(default.q), rtol=1e-12, atol=1e-14)
    # inside another transformation the outer compilation decides: no options, no error
    batched = jax.jit(jax.vmap(lambda kp: jaxctrl.simulate(
        scn, jaxctrl.controllers.make("pid", scn.plant, Kp=kp)).q[-1]))(jnp.array([[100.0, 100.0]]))
    assert np.all(np.isfinite(np.asarray(batched)))
