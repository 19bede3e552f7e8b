"""The tuners on closed-form problems: each finds the optimum it should, under one interface."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxctrl import tune


def rosenbrock(x):
    return (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2


def sphere(x):
    return jnp.sum((x - jnp.array([0.3, -0.7, 1.1])) ** 2)


ROSEN = tune.FunctionObjective(rosenbrock, [(-2, 2), (-1, 3)], start=[-1.2, 1.0])
SPHERE = tune.FunctionObjective(sphere, [(-2, 2)] * 3, start=[-1.5, 1.5, -1.5])


def test_nelder_mead_matches_fminsearch_on_rosenbrock():
    # fminsearch from (-1.2, 1) reaches the minimum (1, 1) in ~160 iterations / ~300 evaluations
    res = tune.run(tune.NelderMead(), ROSEN, jax.random.key(0), 300, step_check=False)
    np.testing.assert_allclose(res.best_theta, [1.0, 1.0], atol=1e-5)
    assert res.best_cost < 1e-9 and res.n_evals == 300
    assert np.all(np.diff(res.history["best"]) <= 0)  # the running best never gets worse


def test_nelder_mead_multistart_runs_simplexes_side_by_side():
    res = tune.run(tune.NelderMead(n_starts=4), SPHERE, jax.random.key(0), 150, step_check=False)
    assert res.n_evals == 600 and res.best_cost < 1e-8


@pytest.mark.parametrize("tuner, tol", [
    (tune.PSO(n_particles=20), 1e-4),
    (tune.GA(population=30), 1e-2),
    (tune.GA(population=30, encoding="binary", selection="tournament"), 5e-2),
    (tune.Gradient(n_starts=3, optimizer=optax.sgd(0.2)), 1e-12),
    (tune.Gradient(n_starts=2, mode="forward", optimizer=optax.sgd(0.2)), 1e-8),
    (tune.Evosax("CMA_ES", population_size=12), 1e-6),
], ids=["pso", "ga-real-roulette", "ga-binary-tournament", "gradient-reverse", "gradient-forward", "cma-es"])
def test_population_tuners_find_the_sphere_minimum(tuner, tol):
    res = tune.run(tuner, SPHERE, jax.random.key(3), 60, step_check=False)
    assert res.best_cost < tol, (tuner.name, res.best_cost)
    assert res.n_evals == 60 * tuner.population_size(3)
    assert np.all(np.isfinite(res.history["best"])) and not np.any(np.isnan(res.history["mean"]))


def test_gradient_default_adam_converges():
    res = tune.run(tune.Gradient(n_starts=3), SPHERE, jax.random.key(3), 200, step_check=False)
    assert res.best_cost < 1e-6


def test_pso_update_is_the_constriction_law():
    pso = tune.PSO(n_particles=4)
    box = tune.Box(lo=-jnp.ones(2) * 10, hi=jnp.ones(2) * 10, z0=jnp.zeros(2))
    state = pso.init(jax.random.key(0), box)
    z, _ = pso.ask(None, state, box)
    costs = jnp.array([3.0, 1.0, 2.0, jnp.inf])
    key = jax.random.key(5)
    new = pso.tell(key, state, box, z, costs)
    r1, r2 = jax.random.uniform(key, (2,) + z.shape, dtype=z.dtype)
    gbest = z[1]
    pbest = jnp.where(jnp.isfinite(costs)[:, None], z, state.pbest_x)
    v = 0.7298 * (state.v + 2.05 * r1 * (pbest - z) + 2.05 * r2 * (gbest[None] - z))
    v = jnp.clip(v, -0.2 * 20, 0.2 * 20)
    np.testing.assert_allclose(new.x, jnp.clip(z + v, -10, 10), rtol=1e-12)
    np.testing.assert_allclose(new.gbest_x, gbest)
    assert float(new.gbest_j) == 1.0 and float(new.pbest_j[3]) == np.inf


def test_ga_elitism_keeps_the_best_members():
    ga = tune.GA(population=6, n_elite=2)
    box = tune.Box(lo=-jnp.ones(2), hi=jnp.ones(2), z0=jnp.zeros(2))
    state = ga.init(jax.random.key(0), box)
    z, _ = ga.ask(None, state, box)
    costs = jnp.array([5.0, 0.1, 3.0, 0.2, jnp.inf, 4.0])
    new = ga.tell(jax.random.key(1), state, box, z, costs)
    np.testing.assert_allclose(new.genes[:2], z[jnp.array([1, 3])])


def test_ga_binary_encoding_round_trips():
    ga = tune.GA(encoding="binary", n_bits=12)
    box = tune.Box(lo=jnp.array([-1.0, 0.0]), hi=jnp.array([1.0, 5.0]), z0=jnp.zeros(2))
    z = jnp.array([[0.25, 4.0], [-1.0, 5.0]])
    back = ga._decode(ga._encode_binary(z, box), box)
    np.testing.assert_allclose(back, z, atol=box.width.max() / 2**12)


def test_tuner_hyperparameter_errors():
    with pytest.raises(ValueError, match="n_particles"):
        tune.PSO(n_particles=0)
    with pytest.raises(ValueError, match="selection"):
        tune.GA(selection="rank")
    with pytest.raises(ValueError, match="mode"):
        tune.Gradient(mode="sideways")
    with pytest.raises(ValueError, match="strategy"):
        tune.Evosax("NoSuchES")
    with pytest.raises(ValueError, match="bounds"):
        tune.FunctionObjective(sphere, [(1, 0)] * 3)
    with pytest.raises(ValueError, match="n_iters"):
        tune.run(tune.PSO(), SPHERE, jax.random.key(0), 0, step_check=False)
