"""Forward mode (`jax.jvp`, `jax.jacfwd`) through every solver and both engines, equal to
reverse mode and to central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl._solvers import FIXED_STEP, SOLVERS

# an initial error, so that the cost depends on the gains from the first step
SCN = jaxctrl.scenarios.make("two_link_ch3", t1=0.3, dt=1e-2, q0=[0.1, 0.9])
COMBINATIONS = [(s, e) for s in SOLVERS for e in (("scan", "diffeqsolve") if s in FIXED_STEP else ("diffeqsolve",))]
# the default suite: the scan engine here, diffeqsolve in the jacfwd test below; the rest: -m slow
DEFAULT_SET = {("rk4", "scan")}


def _cost(kp, solver, engine, autodiff):
    ctrl = jaxctrl.controllers.make("pid", SCN.plant, Kp=kp)
    traj = jaxctrl.simulate(SCN, ctrl, solver=solver, engine=engine, autodiff=autodiff,
                            rtol=1e-10, atol=1e-12)
    return jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error))


@pytest.mark.parametrize("solver, engine", [
    pytest.param(s, e, marks=() if (s, e) in DEFAULT_SET else pytest.mark.slow) for s, e in COMBINATIONS])
def test_jvp_equals_reverse_mode_and_finite_differences(solver, engine):
    kp = jnp.array([400.0, 300.0])
    direction = jnp.array([1.0, -0.5])
    forward = jax.jit(lambda k: jax.jvp(lambda x: _cost(x, solver, engine, "forward"), (k,), (direction,))[1])
    grad = jax.jit(jax.grad(lambda k: _cost(k, solver, engine, "reverse")))
    value = jax.jit(lambda k: _cost(k, solver, engine, "reverse"))
    h = 1e-2
    fd = (value(kp + h * direction) - value(kp - h * direction)) / (2 * h)
    reverse = grad(kp) @ direction
    np.testing.assert_allclose(forward(kp), reverse, rtol=1e-9)
    np.testing.assert_allclose(forward(kp), fd, rtol=1e-5)
    assert abs(float(fd)) > 1e-9  # the cost does depend on the gains


def test_jacfwd_of_per_joint_gains_and_the_forward_option():
    kp = jnp.array([400.0, 300.0])
    jac = jax.jit(jax.jacfwd(lambda k: _cost(k, "rk4", "diffeqsolve", "forward")))(kp)
    # the unrolled stages of the scan engine go through jvp with the default option too
    _, tangent = jax.jvp(lambda k: _cost(k, "rk4", "scan", "reverse"), (kp,), (jnp.array([0.0, 1.0]),))
    np.testing.assert_allclose(tangent, jac[1], rtol=1e-9)
    # diffrax's checkpointed loop does not, and the program never changes by itself under a
    # transformation: the option is what selects the forward-mode loops
    with pytest.raises(Exception, match="jvp"):
        jax.jvp(lambda k: _cost(k, "rk4", "diffeqsolve", "reverse"), (kp,), (jnp.array([0.0, 1.0]),))
    value = jax.jit(lambda k: _cost(k, "rk4", "diffeqsolve", "forward"))
    h = 1e-2
    fd = (value(kp.at[0].add(h)) - value(kp.at[0].add(-h))) / (2 * h)
    np.testing.assert_allclose(jac[0], fd, rtol=1e-5)


@pytest.mark.slow
def test_forward_gradients_of_an_objective_on_an_adaptive_solver():
    from jaxctrl import tune

    obj = tune.objective(SCN, "pid", ["Kp", "Kd"], solver="dopri5")
    rows = jnp.array([[400.0, 60.0], [800.0, 90.0]])
    c_f, g_f = tune.gradients(obj, rows, mode="forward")
    c_r, g_r = tune.gradients(obj, rows, mode="reverse")
    np.testing.assert_allclose(c_f, c_r, rtol=1e-12)
    np.testing.assert_allclose(g_f, g_r, rtol=1e-8)
