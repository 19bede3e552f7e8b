"""`tune.objective` on any controller Module: names and selectors, user-written controllers,
network weights under the gradient tuner, and no registry inside the traced cost."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctrl
from jaxctrl import tune
from jaxctrl.controllers import AbstractController, computed_torque, no_state

# started 0.2 rad off the reference: the costs measure a transient, not rounding
_BASE = jaxctrl.scenarios.make("two_link_ch3", t1=0.3)
SCN = eqx.tree_at(lambda s: s.q0, _BASE, _BASE.q0 + 0.2)


class StateFeedback(AbstractController):
    """A user's law, never registered: tau = D (qdd_d + kp e + kd ed + K [e; ed]) + h."""

    model: object
    kp: jax.Array
    kd: jax.Array
    K: jax.Array  # (n, 2n) learned feedback weights

    def init(self, scenario):
        return no_state(scenario)

    def __call__(self, t, measurement, reference, state):
        e = reference.q - measurement.q
        ed = reference.qd - measurement.qd
        u = self.kp * e + self.kd * ed + self.K @ jnp.concatenate([e, ed])
        return computed_torque(self.model, measurement, reference.qdd + u)

    def state_derivative(self, t, measurement, reference, state):
        return state


def _user(kp=20.0, kd=5.0):
    n = SCN.n_dof
    return StateFeedback(model=SCN.plant.nominal_model, kp=jnp.asarray(kp), kd=jnp.asarray(kd),
                         K=jnp.zeros((n, 2 * n)))


def test_names_and_selectors_reach_the_same_leaves():
    by_name = tune.objective(SCN, "pidsmcb", ["Kp", "K_w[1]"])
    by_selector = tune.objective(SCN, "pidsmcb", {"Kp": lambda c: c.surface.Kp, "K_w[1]": "K_w[1]"})
    theta = jnp.array([500.0, 700.0])
    a = by_name.controller_for(theta)
    np.testing.assert_allclose(a.surface.Kp, [500.0, 500.0])
    np.testing.assert_allclose(a.K_w, [jaxctrl.controllers.defaults("pidsmcb", SCN.plant)["K_w"], 700.0])
    # the selector tunes every element of the leaf on its own
    b = by_selector.controller_for(jnp.array([500.0, 600.0, 700.0]))
    np.testing.assert_allclose(b.surface.Kp, [500.0, 600.0])
    np.testing.assert_allclose(b.K_w, a.K_w)
    assert by_selector.dim == 3 and by_selector.params == ("Kp", "K_w[1]")
    named = by_selector.named(jnp.array([500.0, 600.0, 700.0]))
    assert named == {"Kp": [500.0, 600.0], "K_w[1]": 700.0}
    # an indexed selector is the same as the indexed name
    indexed = tune.objective(SCN, "pidsmcb", {"w": lambda c: c.K_w[1]})
    np.testing.assert_allclose(indexed.controller_for(jnp.array([700.0])).K_w, a.K_w)
    # an instance is accepted as the controller: its K_w[1] at 700 is by_name at theta
    on_instance = tune.objective(SCN, a, {"w": lambda c: c.K_w[1]})
    np.testing.assert_allclose(on_instance(jnp.array([700.0])), by_name(theta), rtol=1e-12)


def test_the_cost_never_goes_through_the_registry(monkeypatch):
    obj = tune.objective(SCN, "pid", ["Kp", "Kd"])
    expected = obj(jnp.array([400.0, 50.0]))

    def refuse(*args, **kwargs):
        raise AssertionError("controllers.make called inside the cost")

    monkeypatch.setattr(jaxctrl.controllers, "make", refuse)
    np.testing.assert_allclose(jax.jit(lambda t: obj(t))(jnp.array([400.0, 50.0])), expected, rtol=1e-12)
    import pathlib
    for source in pathlib.Path(tune.__file__).parent.glob("*.py"):
        assert "_catalogue" not in source.read_text(), source


def test_a_user_controller_tuned_by_pso_keyed_by_the_names_given():
    obj = tune.objective(SCN, _user(), ["kp", "kd"], bounds={"kp": (1.0, 2000.0), "kd": (1.0, 200.0)})
    assert obj.label == "StateFeedback"
    res = tune.run(tune.PSO(n_particles=8), obj, jax.random.key(0), 4, progress=False, step_check=False)
    assert set(res.best_params) == {"kp", "kd"}
    start = float(obj(obj.decode(obj.z0)))
    assert res.best_cost < 0.5 * start
    theta = jnp.array([res.best_params["kp"], res.best_params["kd"]])
    np.testing.assert_allclose(obj(theta), res.best_cost, rtol=1e-9)


def test_the_gradient_tuner_trains_network_weights_of_a_user_controller():
    obj = tune.objective(SCN, _user(), {"K": lambda c: c.K}, bounds={"K": (-500.0, 500.0)})
    assert obj.dim == 2 * 2 * SCN.n_dof
    start = float(obj(obj.decode(obj.z0)))
    res = tune.run(tune.Gradient(optimizer=__import__("optax").adam(3.0), n_starts=1), obj,
                   jax.random.key(1), 25, progress=False, step_check=False)
    K = np.asarray(res.best_params["K"])
    assert K.shape == (SCN.n_dof, 2 * SCN.n_dof)
    assert res.best_cost < 0.5 * start
    # the tuned weights are the controller's: the same cost from a fresh rollout
    tuned = eqx.tree_at(lambda c: c.K, _user(), jnp.asarray(K))
    traj = jaxctrl.simulate(SCN, tuned, save_every=10)
    np.testing.assert_allclose(jnp.sum(jaxctrl.metrics.iste(traj.ts, traj.error)), res.best_cost,
                               rtol=1e-9)


@pytest.mark.slow
def test_objective_over_weights_is_transformable():
    obj = tune.objective(SCN, _user(), {"K": lambda c: c.K}, bounds={"K": (-500.0, 500.0)})
    thetas = jnp.stack([jnp.zeros(obj.dim), jnp.full(obj.dim, 3.0)])
    f = jax.jit(lambda t: obj(t))
    np.testing.assert_allclose(jax.jit(jax.vmap(lambda t: obj(t)))(thetas), [f(t) for t in thetas], rtol=1e-12)
    g = jax.grad(obj)(thetas[1])
    i, h = 0, 1e-4
    fd = (f(thetas[1].at[i].add(h)) - f(thetas[1].at[i].add(-h))) / (2 * h)
    np.testing.assert_allclose(g[i], fd, rtol=1e-5)


def test_instance_errors_are_clear():
    with pytest.raises(ValueError, match="unknown gain 'Kq'.*'kp'"):
        tune.objective(SCN, _user(), ["Kq"])
    with pytest.raises(ValueError, match="selector of parameter 'w' must return an array leaf"):
        tune.objective(SCN, _user(), {"w": lambda c: "K"})
    with pytest.raises(ValueError, match="selector of parameter 'w' could not be applied"):
        tune.objective(SCN, _user(), {"w": lambda c: c.missing})
    with pytest.raises(ValueError, match="set the same gain twice"):
        tune.objective(SCN, _user(), {"a": lambda c: c.K[0], "b": lambda c: c.K})
    with pytest.raises(ValueError, match="set it on the controller instance"):
        tune.objective(SCN, _user(), ["kp"], gains={"kp": 1.0})
    with pytest.raises(ValueError, match="registered controller name .* or an AbstractController"):
        tune.objective(SCN, 3.0, ["kp"])
    three = jaxctrl.scenarios.make("three_link_ch3", t1=0.3)
    with pytest.raises(ValueError, match="2 joints"):
        tune.objective(three, _user(), ["kp"])
    # names a registered controller does not list as gains are refused by name
    with pytest.raises(ValueError, match="unknown gain 'centres'"):
        tune.objective(SCN, "nnsmc", ["centres"])


def test_checkpoints_tell_controllers_apart_by_their_untuned_values():
    # two instances of one class differing only in an untuned gain are different problems
    a = tune.objective(SCN, _user(kd=5.0), ["kp"])
    b = tune.objective(SCN, _user(kd=6.0), ["kp"])
    assert a.describe() != b.describe()
    assert a.describe() == tune.objective(SCN, _user(kd=5.0), ["kp"]).describe()
    fixed = tune.objective(SCN, "pid", ["Kp"], gains={"Ki": 0.0})
    assert fixed.describe() != tune.objective(SCN, "pid", ["Kp"]).describe()
