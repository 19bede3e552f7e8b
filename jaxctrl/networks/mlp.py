"""The two-layer feed-forward network of §3.3.1 (MATLAB `fitnet(10)`), trained by
Levenberg-Marquardt through optimistix.

    y = W2 tansig(W1 x_s + b1) + b2,   x_s, y scaled to [-1, 1] (MATLAB `mapminmax`)

with 10 sigmoid hidden neurons (MATLAB's `tansig`, tanh; `activation="logsig"` for the
logistic) and a linear output layer. The scaling is part of the Module, so the model maps
natural units to natural units. `fit_mlp` minimises the sum of squared errors with
`optimistix.LevenbergMarquardt` (a trust-region damping adaptation in place of `trainlm`'s
mu x10 / x0.1 rule), stopping after `max_epochs` steps or when the steps and the error stop
changing (the tolerances `rtol`, `atol`, optimistix's stand-in for `trainlm`'s minimum
gradient). Weights start from Nguyen-Widrow (MATLAB `initnw`). `n_inits` random starts are
trained side by side in one `vmap` and the one with the least training error is returned.

MATLAB's default division of the data into 70/15/15 % train/validation/test with early
stopping on the validation error is not done: the thesis's 110 training points are all
training points here (pass held-out data to evaluate).
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._custom_types import Array

_ACTIVATIONS = {"tansig": jnp.tanh, "logsig": jax.nn.sigmoid}


class MLP(eqx.Module):
    """x (n_in,) -> y (n_out,) (or a scalar where `scalar_output`), natural units both sides."""

    W1: Array  # (hidden, n_in)
    b1: Array
    W2: Array  # (n_out, hidden)
    b2: Array
    x_lo: Array
    x_hi: Array
    y_lo: Array
    y_hi: Array
    activation: str = eqx.field(static=True, default="tansig")
    scalar_output: bool = eqx.field(static=True, default=False)

    def __check_init__(self):
        if self.activation not in _ACTIVATIONS:
            raise ValueError(f"MLP: parameter 'activation' must be one of {list(_ACTIVATIONS)}, "
                             f"got {self.activation!r}")

    def scaled(self, xs):
        """The network on inputs already scaled to [-1, 1]; outputs in [-1, 1] units."""
        return self.W2 @ _ACTIVATIONS[self.activation](self.W1 @ xs + self.b1) + self.b2

    def __call__(self, x):
        x = jnp.atleast_1d(jnp.asarray(x))
        xs = _to_unit(x, self.x_lo, self.x_hi)
        y = _from_unit(self.scaled(xs), self.y_lo, self.y_hi)
        return y[0] if self.scalar_output else y


def _to_unit(v, lo, hi):
    span = jnp.where(hi > lo, hi - lo, 1.0)
    return 2.0 * (v - lo) / span - 1.0


def _from_unit(u, lo, hi):
    span = jnp.where(hi > lo, hi - lo, 1.0)
    return lo + 0.5 * (u + 1.0) * span


def nguyen_widrow(key, n_in: int, hidden: int, n_out: int):
    """(W1, b1, W2, b2) of MATLAB's `initnw` for inputs in [-1, 1]."""
    k1, k2, k3, k4 = jax.random.split(key, 4)
    beta = 0.7 * hidden ** (1.0 / n_in)
    W1 = jax.random.uniform(k1, (hidden, n_in), minval=-1.0, maxval=1.0)
    W1 = beta * W1 / jnp.linalg.norm(W1, axis=1, keepdims=True)
    b1 = beta * jax.random.uniform(k2, (hidden,), minval=-1.0, maxval=1.0)
    W2 = jax.random.uniform(k3, (n_out, hidden), minval=-0.5, maxval=0.5)
    b2 = jax.random.uniform(k4, (n_out,), minval=-0.5, maxval=0.5)
    return W1, b1, W2, b2


class MLPHistory(NamedTuple):
    """train_rmse (n_inits,) of each start; steps taken; whether optimistix converged; best start."""

    train_rmse: np.ndarray
    steps: np.ndarray
    converged: np.ndarray
    best_init: int


def _weights(model):
    return (model.W1, model.b1, model.W2, model.b2)


@eqx.filter_jit
def _train(models, xs, ys, max_epochs, rtol, atol):
    def one(model):
        def residuals(weights, _):
            m = eqx.tree_at(_weights, model, weights)
            return jax.vmap(m.scaled)(xs) - ys
        solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)
        sol = optx.least_squares(residuals, solver, _weights(model), max_steps=max_epochs, throw=False)
        trained = eqx.tree_at(_weights, model, sol.value)
        return trained, sol.stats["num_steps"], sol.result == optx.RESULTS.successful
    return jax.vmap(one)(models)


def fit_mlp(x, y, hidden: int = 10, key=None, *, n_inits: int = 1, max_epochs: int = 1000,
            activation: str = "tansig", rtol: float = 1e-10, atol: float = 1e-12):
    """Train an MLP on x (N,) or (N, n_in), y (N,) or (N, n_out) by Levenberg-Marquardt.

    Returns (model, history): the start with the least training RMSE (natural units) and
    every start's figures. key: the random starts' key (default `jax.random.key(0)`).
    """
    owner = "networks.fit_mlp"
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    scalar = y.ndim == 1
    x2 = x[:, None] if x.ndim == 1 else x
    y2 = y[:, None] if y.ndim == 1 else y
    if x2.ndim != 2 or y2.ndim != 2 or x2.shape[0] != y2.shape[0] or x2.shape[0] < 2:
        raise ValueError(f"{owner}: parameters 'x', 'y' must be (N, n_in) and (N,) or (N, n_out) "
                         f"with the same N >= 2, got shapes {x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x2)) and np.all(np.isfinite(y2))):
        raise ValueError(f"{owner}: parameters 'x', 'y' must be finite")
    for name, value in (("hidden", hidden), ("n_inits", n_inits), ("max_epochs", max_epochs)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{owner}: parameter {name!r} must be an integer >= 1, got {value!r}")
    if activation not in _ACTIVATIONS:
        raise ValueError(f"{owner}: parameter 'activation' must be one of {list(_ACTIVATIONS)}, "
                         f"got {activation!r}")
    key = jax.random.key(0) if key is None else key
    lo_x, hi_x, lo_y, hi_y = (jnp.asarray(v) for v in (x2.min(0), x2.max(0), y2.min(0), y2.max(0)))
    keys = jax.random.split(key, int(n_inits))

    def build(k):
        W1, b1, W2, b2 = nguyen_widrow(k, x2.shape[1], int(hidden), y2.shape[1])
        return MLP(W1=W1, b1=b1, W2=W2, b2=b2, x_lo=lo_x, x_hi=hi_x, y_lo=lo_y, y_hi=hi_y,
                   activation=activation, scalar_output=scalar)

    models = jax.vmap(build)(keys)
    xs = _to_unit(jnp.asarray(x2), lo_x[None], hi_x[None])
    ys = _to_unit(jnp.asarray(y2), lo_y[None], hi_y[None])
    trained, steps, result = _train(models, xs, ys, int(max_epochs), float(rtol), float(atol))
    rmse = jax.vmap(lambda m: jnp.sqrt(jnp.mean((jax.vmap(m)(jnp.asarray(x)) - jnp.asarray(y)) ** 2)))(trained)
    rmse = np.asarray(rmse)
    best = int(np.nanargmin(np.where(np.isfinite(rmse), rmse, np.inf)))
    model = jax.tree_util.tree_map(lambda v: v[best], trained)
    return model, MLPHistory(train_rmse=rmse, steps=np.asarray(steps), converged=np.asarray(result),
                             best_init=best)
