"""The closed-form arms against the autodiff Lagrangian builder, their reference: D, C, C qd,
G, V and the forward dynamics agree to 1e-12 at random states, for every parameter set the
thesis uses and for random ones."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl.plants import (AbstractLagrangianManipulator, OtdirmLagrangian, PlanarChain,
                            PlanarChainLagrangian)


def _terms(plant, q, qd, tau):
    return dict(D=plant.mass_matrix(q), C=plant.coriolis(q, qd), Cqd=plant.coriolis_torque(q, qd),
                G=plant.gravity(q), V=plant.potential_energy(q),
                qdd=plant.forward_dynamics(q, qd, tau))


_batched_terms = jax.jit(jax.vmap(_terms, in_axes=(None, 0, 0, 0)))


def _random_states(n, count=400, seed=0):
    k1, k2, k3 = jax.random.split(jax.random.key(seed), 3)
    q = jax.random.uniform(k1, (count, n), minval=-4.0, maxval=4.0)
    qd = jax.random.uniform(k2, (count, n), minval=-20.0, maxval=20.0)
    tau = jax.random.uniform(k3, (count, n), minval=-50.0, maxval=50.0)
    return q, qd, tau


def _parameter_sets(name, overrides):
    rng = np.random.default_rng(7)
    defaults = {k: v for k, v in jaxctrl.plants.parameters(name).items()
                if k not in ("friction",) and v is not None}
    sets = [dict(), *overrides]
    for _ in range(3):  # +-30 % around the thesis values
        sets.append({k: float(v) * rng.uniform(0.7, 1.3) for k, v in defaults.items() if k != "g"})
    return sets


def _assert_agree(closed, reference):
    assert not isinstance(closed, AbstractLagrangianManipulator)
    assert isinstance(reference, AbstractLagrangianManipulator)
    q, qd, tau = _random_states(closed.n_dof)
    ours, ref = _batched_terms(closed, q, qd, tau), _batched_terms(reference, q, qd, tau)
    for key in ours:
        scale = max(1.0, float(jnp.max(jnp.abs(ref[key]))))
        np.testing.assert_allclose(ours[key], ref[key], rtol=0, atol=1e-12 * scale, err_msg=key)


@pytest.mark.parametrize("params", _parameter_sets("otdirm", [dict(g=9.8), dict(friction=False)]))
def test_otdirm_closed_form_equals_its_lagrangian(params):
    plant = jaxctrl.plants.make("otdirm", **params)
    reference = plant.lagrangian_reference()
    assert isinstance(reference, OtdirmLagrangian)
    _assert_agree(plant, reference)


@pytest.mark.parametrize("params", _parameter_sets("three_link_planar", [dict(g=9.81)]))
def test_three_link_closed_form_equals_its_lagrangian(params):
    plant = jaxctrl.plants.make("three_link_planar", **params)
    reference = plant.lagrangian_reference()
    assert isinstance(reference, PlanarChainLagrangian)
    _assert_agree(plant, reference)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_planar_chains_of_any_length_equal_their_lagrangian(n):
    rng = np.random.default_rng(n)
    chain = PlanarChain(masses=rng.uniform(1, 5, n), lengths=rng.uniform(0.2, 0.8, n), g=9.8)
    _assert_agree(chain, chain.lagrangian_reference())


def test_closed_form_arms_do_not_differentiate_at_run_time():
    """The closed-loop vector field of the closed-form arms is small and holds no derivative
    machinery; the autodiff reference's is several times larger."""
    from jaxctrl.closed_loop import vector_field as _closed_loop

    def count(jaxpr):  # equations, through nested jaxprs (jit calls, control flow)
        inner = [v.jaxpr for e in jaxpr.eqns for v in e.params.values()
                 if hasattr(v, "jaxpr") and hasattr(v, "consts")]
        return len(jaxpr.eqns) + sum(count(j) for j in inner)

    sizes = {}
    for label, plant in (("closed", jaxctrl.plants.make("otdirm")),
                         ("autodiff", jaxctrl.plants.make("otdirm").lagrangian_reference())):
        scn = jaxctrl.scenarios.make("otdirm_ch4", t1=0.01, plant=plant)
        ctrl = jaxctrl.controllers.make("bsmc", plant)
        y0 = (scn.plant.initial_state(scn.q0, scn.qd0), ctrl.init(scn))
        sizes[label] = count(jax.make_jaxpr(_closed_loop)(0.0, y0, (scn, ctrl)).jaxpr)
    assert sizes["closed"] < 400 and sizes["autodiff"] > 3 * sizes["closed"]
