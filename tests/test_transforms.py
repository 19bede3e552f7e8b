"""Every plant and controller under jit, vmap and grad; every fixed-step solver converges."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from conftest import representative
from jaxctrl.disturbances import SinusoidalDisturbance


@pytest.mark.parametrize("name", jaxctrl.plants.names())
def test_plant_dynamics_jit_vmap_grad(name):
    plant = jaxctrl.plants.make(name)
    n = plant.n_dof
    q = jnp.linspace(0.1, 0.5, n)
    state = plant.initial_state(q, 0.3 * jnp.ones(n))
    f = jax.jit(lambda p, s, tau: p.dynamics(0.0, s, tau))
    out = f(plant, state, jnp.ones(n))
    batched = jax.vmap(lambda s: f(plant, s, jnp.ones(n)))(
        jax.tree_util.tree_map(lambda a: jnp.stack([a, 2 * a, 3 * a]), state))
    for a, b in zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(batched)):
        np.testing.assert_allclose(a, b[0], rtol=1e-12)
    param = plant.parameter_names[0]
    def accel_norm(value):
        p = eqx.tree_at(lambda m: getattr(m, param), plant, value)
        return sum(jnp.sum(x**2) for x in jax.tree_util.tree_leaves(p.dynamics(0.0, state, jnp.ones(n))))
    g = jax.grad(accel_norm)(getattr(plant, param))
    assert np.all(np.isfinite(np.asarray(g))) and np.any(np.asarray(g) != 0)


def test_vmap_over_disturbance_amplitudes():
    base = jaxctrl.scenarios.make("two_link_lab", t1=0.5)
    ctrl = jaxctrl.controllers.make("pid", base.plant)
    def final_error(amplitude):
        scn = eqx.tree_at(lambda s: s.disturbance, base, SinusoidalDisturbance(amplitude, 5.0))
        return jnp.max(jnp.abs(jaxctrl.simulate(scn, ctrl, save_every=10).error))
    amps = jnp.array([[0.0, 0.0], [0.5, 0.55], [2.0, 2.2]])
    errs = jax.vmap(final_error)(amps)
    assert errs.shape == (3,) and float(errs[0]) < float(errs[1]) < float(errs[2])
    np.testing.assert_allclose(errs[1], final_error(amps[1]), rtol=1e-12)


@pytest.mark.parametrize("solver,order", [("euler", 1), ("heun", 2), ("midpoint", 2), ("ralston", 2), ("rk4", 4)])
def test_fixed_step_solvers_converge_at_their_order(solver, order):
    scn = lambda dt: jaxctrl.scenarios.make("two_link_lab", t1=0.4, dt=dt, friction=False)
    ctrl = jaxctrl.controllers.make("pd", scn(1e-3).plant)
    exact = jaxctrl.simulate(scn(1e-3), ctrl, solver="dopri8", rtol=1e-12, atol=1e-12).q[-1]
    errs = [float(jnp.max(jnp.abs(jaxctrl.simulate(scn(dt), ctrl, solver=solver).q[-1] - exact)))
            for dt in (4e-3, 2e-3)]
    observed = np.log2(errs[0] / errs[1])
    assert abs(observed - order) < 0.35, (errs, observed)


# every registered controller on its thesis scenario: jit, vmap over gain sets, grad of ISTE
_scenario_of = jaxctrl.controllers.thesis_scenario


# the controllers with gains, but the learned-scheduling ones: a Scheduled controller runs its
# base law (in this list) at the models' gains, and tests/test_schedule.py checks jit, vmap and
# grad of Scheduled through the level and the models' weights
_SCHEDULED = ("absmc", "nn_apidsmcb", "anfis_apidsmcb")
_ALL = [n for n in jaxctrl.controllers.names()
        if jaxctrl.controllers.gain_names(n) and n not in _SCHEDULED]


def _check_jit_vmap_grad(name, **simulate_options):
    """jit, vmap over two gain sets and grad of ISTE, in one compiled function."""
    scn = jaxctrl.scenarios.make(_scenario_of(name), t1=0.02)
    gains = jaxctrl.controllers.defaults(name, scn.plant)
    names = jaxctrl.controllers.gain_names(name)

    def cost(values):
        ctrl = jaxctrl.controllers.make(name, scn.plant, **dict(zip(names, values)))
        traj = jaxctrl.simulate(scn, ctrl, save_every=10, **simulate_options)
        return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error)) + jnp.sum(traj.tau[-1] ** 2) * 1e-6

    values = [jnp.asarray(gains[g], dtype=float) * jnp.ones(scn.n_dof) for g in names]
    stacked = [jnp.stack([v, 1.1 * v]) for v in values]
    everything = jax.jit(lambda v, s: (cost(v), jax.vmap(cost)(s), jax.grad(cost)(v)))
    c0, batch, grads = everything(values, stacked)
    assert np.isfinite(float(c0))
    # one program, compiled once for a single rollout and once vectorised: the machine code
    # differs in its last bits, which a sliding-mode boundary layer (K_w / phi ~ 1e4-1e5)
    # amplifies ~1e3-fold (PIDSMCB on the fast path: 1.05e-10 relative)
    np.testing.assert_allclose(batch[0], c0, rtol=1e-9)
    assert batch[1] != batch[0]  # the second row is its own rollout
    for g, gname in zip(grads, names):
        assert np.all(np.isfinite(np.asarray(g))), gname
    assert any(np.any(np.asarray(g) != 0) for g in grads)


# Every controller's law, as written, under the three transformations, on Euler steps of the
# plain path. The default suite runs one law of each kind (computed torque, PID sliding
# surface with an integral, integral terminal, NN, NN + observer); the other 17 run with the
# slow checks (each is a ~9 s reverse-mode compilation; the suite's 15 minutes)
_DEFAULT_SUITE = ("pd", "pidsmcb", "ibtsmc", "nnbsmc", "nnaoibtsmc")


@pytest.mark.parametrize("name", representative(_ALL, _DEFAULT_SUITE))
def test_every_controller_jit_vmap_grad_on_its_scenario(name):
    _check_jit_vmap_grad(name, solver="euler", fast_paths=False)


# The same through what a user gets by default (RK4, the CPU fast paths): ~9 min on 2 cores.
@pytest.mark.slow
@pytest.mark.parametrize("name", _ALL)
def test_every_controller_jit_vmap_grad_on_the_default_path(name):
    _check_jit_vmap_grad(name)
