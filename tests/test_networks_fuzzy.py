"""Membership functions against closed forms and scikit-fuzzy; ANFIS and MLP training."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from jaxctrl import networks
from jaxctrl.networks import MEMBERSHIP_FUNCTIONS as MF

skfuzzy = pytest.importorskip("skfuzzy")

X = np.concatenate([np.linspace(-3.0, 3.0, 61), np.random.default_rng(0).uniform(-4, 4, 200)])
PARAMS = {  # MATLAB argument order
    "gaussmf": (0.7, 0.3), "gauss2mf": (0.5, -0.4, 0.8, 0.6), "pimf": (-2.0, -0.5, 0.5, 2.5),
    "dsigmf": (5.0, -1.0, 4.0, 1.5), "psigmf": (5.0, -1.0, -4.0, 1.5), "gbellmf": (1.2, 2.5, 0.2),
    "trimf": (-1.0, 0.5, 2.0), "trapmf": (-2.0, -1.0, 1.0, 2.5),
}


def _reference(name, x, p):
    """scikit-fuzzy with MATLAB's argument order (and MATLAB's |f1 - f2| for dsigmf)."""
    if name == "gaussmf":
        return skfuzzy.gaussmf(x, p[1], p[0])
    if name == "gauss2mf":
        return skfuzzy.gauss2mf(x, p[1], p[0], p[3], p[2])
    if name == "pimf":
        return skfuzzy.pimf(x, *p)
    if name == "dsigmf":
        return np.abs(skfuzzy.dsigmf(x, p[1], p[0], p[3], p[2]))
    if name == "psigmf":
        return skfuzzy.psigmf(x, p[1], p[0], p[3], p[2])
    if name == "gbellmf":
        return skfuzzy.gbellmf(x, *p)
    if name == "trimf":
        return skfuzzy.trimf(x, list(p))
    return skfuzzy.trapmf(x, list(p))


def test_the_eight_names():
    assert set(MF) == {"gaussmf", "gauss2mf", "pimf", "dsigmf", "psigmf", "gbellmf", "trimf", "trapmf"}


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_membership_function_equals_scikit_fuzzy(name):
    p = PARAMS[name]
    np.testing.assert_allclose(MF[name](jnp.asarray(X), *p), _reference(name, X, p), atol=1e-12)


def test_closed_forms_at_breakpoints():
    assert float(MF["trimf"](0.5, -1.0, 0.5, 2.0)) == 1.0
    assert float(MF["trimf"](-1.0, -1.0, 0.5, 2.0)) == 0.0
    assert float(MF["trimf"](1.25, -1.0, 0.5, 2.0)) == 0.5
    assert float(MF["trimf"](0.0, 0.0, 0.0, 1.0)) == 1.0  # a = b: MATLAB's left edge at the peak
    assert float(MF["trapmf"](0.0, -2.0, -1.0, 1.0, 2.5)) == 1.0
    assert float(MF["trapmf"](-1.5, -2.0, -1.0, 1.0, 2.5)) == 0.5
    np.testing.assert_allclose(MF["gaussmf"](0.3 + 0.7, 0.7, 0.3), np.exp(-0.5))
    np.testing.assert_allclose(MF["gbellmf"](0.2 + 1.2, 1.2, 2.5, 0.2), 0.5)  # |x - c| = a
    np.testing.assert_allclose(MF["gauss2mf"](0.0, 0.5, -0.4, 0.8, 0.6), 1.0)  # between c1, c2
    np.testing.assert_allclose(MF["pimf"](-1.25, -2.0, -0.5, 0.5, 2.5), 0.5)  # smf's midpoint
    np.testing.assert_allclose(MF["psigmf"](-1.0, 5.0, -1.0, -4.0, 1.5), 0.5 / (1 + np.exp(-10.0)))
    np.testing.assert_allclose(MF["dsigmf"](-1.0, 5.0, -1.0, 4.0, 1.5),
                               abs(0.5 - 1 / (1 + np.exp(10.0))))


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_gradients_are_finite_everywhere_kinks_included(name):
    p = np.asarray(PARAMS[name])
    fn = MF[name]
    grad = jax.jit(jax.vmap(jax.grad(lambda x, q: fn(x, *q), argnums=(0, 1)), in_axes=(0, None)))
    kinks = np.concatenate([p, [0.0, 0.5 * (p[0] + p[1])], X[:20]])
    gx, gp = grad(jnp.asarray(kinks), jnp.asarray(p))
    assert np.all(np.isfinite(gx)) and np.all(np.isfinite(gp)), name
    # degenerate parameters (zero widths, coincident feet) too
    degenerate = np.where(np.arange(p.size) % 2 == 0, 0.0, p) if name != "gbellmf" else np.array([0.0, 2.0, 0.0])
    if name in ("trimf", "trapmf", "pimf"):
        degenerate = np.zeros_like(p)
    gx, gp = grad(jnp.asarray(kinks), jnp.asarray(degenerate))
    assert np.all(np.isfinite(gx)) and np.all(np.isfinite(gp)), name
    # away from kinks the gradient is the finite difference
    x0, h = 0.123, 1e-6
    fd = (fn(x0 + h, *p) - fn(x0 - h, *p)) / (2 * h)
    np.testing.assert_allclose(jax.grad(lambda x: fn(x, *p))(x0), fd, rtol=1e-5, atol=1e-8)


def _target(x):
    return 500.0 + 300.0 * np.sin(0.4 * x) + 20.0 * x


@pytest.fixture(scope="module")
def smooth_data():
    x = np.linspace(0.0, 11.0, 110)
    return x[:, None], _target(x)


def test_anfis_hybrid_learning_fits_and_beats_frozen_premises(smooth_data):
    x, y = smooth_data
    model, history = networks.fit_anfis(x, y, mf="gauss2mf", n_mfs=10, epochs=300)
    frozen, frozen_history = networks.fit_anfis(x, y, mf="gauss2mf", n_mfs=10, epochs=300,
                                                train_premise=False)
    assert history.train_rmse.shape == (300,)
    assert history.train_rmse.min() < 0.05  # on targets spanning ~600
    assert history.train_rmse.min() < 0.2 * frozen_history.train_rmse.min()
    # the model returned is the best epoch's, evaluated afresh
    rmse = float(jnp.sqrt(jnp.mean((jax.vmap(model)(jnp.asarray(x)) - y) ** 2)))
    np.testing.assert_allclose(rmse, history.train_rmse.min(), rtol=1e-6)
    # held-out points between the training grid
    xt = np.array([1.75, 2.85, 7.55, 9.35, 10.82])
    np.testing.assert_allclose(jax.vmap(model)(jnp.asarray(xt[:, None])), _target(xt), atol=0.5)


def test_anfis_module_is_a_sugeno_system():
    # two inputs, a grid of 2 x 3 rules: the output is the wbar-weighted consequents
    premise = jnp.stack([networks.membership.initial_params("gaussmf", 0, 1, 3)] * 2)
    consequent = jnp.arange(27.0).reshape(9, 3) / 10
    model = networks.ANFIS(premise=premise, consequent=consequent, mf="gaussmf")
    x = jnp.array([0.3, 0.8])
    mu = np.array([[MF["gaussmf"](x[i], *premise[i, j]) for j in range(3)] for i in range(2)])
    w = np.array([mu[0, a] * mu[1, b] for a in range(3) for b in range(3)])
    f = np.asarray(consequent[:, :2] @ x + consequent[:, 2])
    np.testing.assert_allclose(model(x), w @ f / w.sum(), rtol=1e-12)
    assert model.n_rules == 9
    g = jax.grad(lambda m: m(x))(model)
    assert np.all(np.isfinite(g.premise)) and np.all(np.isfinite(g.consequent))
    batch = jax.jit(jax.vmap(model))(jnp.stack([x, x + 0.1]))
    np.testing.assert_allclose(batch[0], model(x), rtol=1e-12)


def test_anfis_checking_data_select_the_epoch(smooth_data):
    x, y = smooth_data
    xc = np.array([[1.75], [2.85], [7.55], [9.35], [10.82]])
    _, history = networks.fit_anfis(x, y, epochs=40, check=(xc, _target(xc[:, 0])))
    assert history.check_rmse.shape == (40,)
    assert history.best_epoch == int(np.argmin(history.check_rmse))


@pytest.mark.slow  # moved out of the default suite's 15 minutes
def test_mlp_levenberg_marquardt_beats_gradient_descent(smooth_data):
    x, y = smooth_data
    model, history = networks.fit_mlp(x[:, 0], y, hidden=10, key=jax.random.key(0), max_epochs=300,
                                      n_inits=2)
    assert history.train_rmse[history.best_init] < 1.0  # on targets spanning ~600
    # vmapped over the starts: each start's figures, the best one returned
    assert history.train_rmse.shape == (2,) and history.best_init == int(np.argmin(history.train_rmse))
    assert model(jnp.array(3.0)).shape == ()
    # plain gradient descent (Adam) from the same initial weights and scaling, same 300 epochs
    from jaxctrl.networks.mlp import _to_unit, nguyen_widrow

    W = nguyen_widrow(jax.random.split(jax.random.key(0), 2)[history.best_init], 1, 10, 1)
    xs = _to_unit(jnp.asarray(x), x.min(), x.max())
    ys = _to_unit(jnp.asarray(y)[:, None], y.min(), y.max())
    probe = model

    def loss(w):
        m = jax.tree_util.tree_map(lambda a: a, probe)
        import equinox as eqx
        m = eqx.tree_at(lambda n: (n.W1, n.b1, n.W2, n.b2), m, w)
        return jnp.mean((jax.vmap(m.scaled)(xs) - ys) ** 2)

    opt = optax.adam(1e-2)
    state = opt.init(W)

    @jax.jit
    def step(w, s):
        g = jax.grad(loss)(w)
        u, s = opt.update(g, s, w)
        return optax.apply_updates(w, u), s

    for _ in range(300):
        W, state = step(W, state)
    gd_rmse = float(jnp.sqrt(loss(W))) * (y.max() - y.min()) / 2
    assert gd_rmse > 10 * history.train_rmse[history.best_init]


def test_mlp_under_jit_vmap_grad_and_errors(smooth_data):
    x, y = smooth_data
    W1, b1, W2, b2 = networks.mlp.nguyen_widrow(jax.random.key(2), 1, 10, 1)
    model = networks.MLP(W1=W1, b1=b1, W2=W2, b2=b2, x_lo=jnp.zeros(1), x_hi=jnp.full(1, 11.0),
                         y_lo=jnp.full(1, y.min()), y_hi=jnp.full(1, y.max()), scalar_output=True)
    # the trained network under jit, vmap and grad (inputs and weights)
    xs = jnp.asarray(x[:5, 0])
    np.testing.assert_allclose(jax.jit(jax.vmap(model))(xs), [model(v) for v in xs], rtol=1e-12)
    g = jax.grad(lambda m: jnp.sum(jax.vmap(m)(xs)))(model)
    assert np.all(np.isfinite(g.W1)) and np.any(g.W1 != 0)
    h = 1e-5
    fd = (model(xs[1] + h) - model(xs[1] - h)) / (2 * h)
    np.testing.assert_allclose(jax.grad(model)(xs[1]), fd, rtol=1e-5)
    with pytest.raises(ValueError, match="'hidden'"):
        networks.fit_mlp(x, y, hidden=0)
    with pytest.raises(ValueError, match="'mf'"):
        networks.fit_anfis(x, y, mf="bell")
    with pytest.raises(ValueError, match="same N"):
        networks.fit_anfis(x, y[:-1])
