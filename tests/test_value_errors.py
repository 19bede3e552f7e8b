"""Value errors that would otherwise give silently wrong numbers: a singular or non-finite mass
matrix is refused before compiling (concrete parameters) or when the rollout runs (traced)."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl

SCN = jaxctrl.scenarios.make("two_link_ch3", t1=0.02)
PID = jaxctrl.controllers.make("pid", SCN.plant)


def _with_m2(m2):
    return eqx.tree_at(lambda s: s.plant.m2, SCN, m2)


@pytest.mark.parametrize("m2", [0.0, float("nan")])
def test_a_singular_or_nan_mass_matrix_is_refused_before_compiling(m2):
    with pytest.raises(ValueError, match="mass matrix"):
        jaxctrl.simulate(_with_m2(m2), PID)


def test_a_traced_singular_mass_matrix_is_an_error_inside_jit_and_vmap():
    rollout = jax.jit(lambda m2: jaxctrl.simulate(_with_m2(m2), PID).q[-1])
    assert np.all(np.isfinite(rollout(jnp.asarray(2.0))))
    with pytest.raises(Exception, match="mass matrix"):
        jax.block_until_ready(rollout(jnp.asarray(0.0)))
    batch = jax.jit(jax.vmap(lambda m2: jaxctrl.simulate(_with_m2(m2), PID).q[-1]))
    assert batch(jnp.array([1.0, 2.0])).shape == (2, 2)
    with pytest.raises(Exception, match="mass matrix"):
        jax.block_until_ready(batch(jnp.array([1.0, 0.0])))


def test_a_diverging_state_is_not_an_error_but_a_status():
    # gains the step cannot resolve blow the state up: a status (and +inf as a tuning cost), never an exception
    wild = jaxctrl.controllers.make("pid", SCN.plant, Kp=1e9, Kd=1e7)  # far beyond RK4 stability at 1e-3 s
    traj = jaxctrl.simulate(jaxctrl.scenarios.make("two_link_ch3", t1=0.5), wild)
    assert int(traj.status) != 0
