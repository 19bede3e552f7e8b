"""ANFIS: first-order Sugeno fuzzy inference on a grid partition, trained by Jang's hybrid
learning (the scheduling models of §2.6 and §3.3.2).

With d inputs, m membership functions per input and the R = m^d rules of the grid,

    mu_ij   = MF(x_i; premise_ij)                       layer 1 (membership grades)
    w_r     = prod_i mu_{i, j_r(i)}                      layer 2 (firing strengths)
    wbar_r  = w_r / sum_r w_r                            layer 3 (normalisation)
    f_r     = p_r . x + q_r                              layer 4 (first-order consequents)
    y       = sum_r wbar_r f_r                           layer 5

`fit_anfis` runs Jang's hybrid learning per epoch: the consequents by least squares with the
premises fixed (y is linear in them), then one gradient step on the premises with the
consequents fixed, of length `step_size` along the normalised gradient; the step grows by 10 %
after four consecutive error reductions and shrinks by 10 % after two consecutive
increase-decrease alternations (MATLAB `anfis`'s defaults 0.01, 1.1, 0.9). The whole epoch
loop is one compiled `lax.scan`; the model returned is the one of the epoch with the least
training error (least checking error when checking data are given), as MATLAB's.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple, Optional

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import Array
from .membership import MEMBERSHIP_FUNCTIONS, N_PARAMS, initial_params

_ORDERED = ("trimf", "trapmf", "pimf")  # parameters that must stay sorted (feet <= shoulders)


class ANFIS(eqx.Module):
    """A first-order Sugeno ANFIS with a grid partition: one input vector (d,) -> a scalar.

    premise: (d, m, P) parameters of the m membership functions of type `mf` on each input;
    consequent: (m^d, d + 1) rows (p_r, q_r) of f_r = p_r . x + q_r.
    """

    premise: Array
    consequent: Array
    mf: str = eqx.field(static=True)

    def __check_init__(self):
        if self.mf not in MEMBERSHIP_FUNCTIONS:
            raise ValueError(f"ANFIS: parameter 'mf' must be one of {list(MEMBERSHIP_FUNCTIONS)}, "
                             f"got {self.mf!r}")

    @property
    def n_inputs(self) -> int:
        return self.premise.shape[0]

    @property
    def n_mfs(self) -> int:
        return self.premise.shape[1]

    @property
    def n_rules(self) -> int:
        return self.n_mfs ** self.n_inputs

    def grades(self, x) -> Array:
        """Membership grades mu (d, m) of one input vector x (d,)."""
        fn = MEMBERSHIP_FUNCTIONS[self.mf]
        params = jnp.moveaxis(self.premise, -1, 0)  # (P, d, m)
        return fn(jnp.asarray(x)[:, None], *params)

    def normalised_strengths(self, x) -> Array:
        """wbar (R,): the rules' normalised firing strengths (layers 1-3)."""
        mu = self.grades(x)
        d, m = mu.shape
        index = np.array(list(itertools.product(range(m), repeat=d)))  # (R, d): rule -> MF per input
        w = jnp.prod(mu[np.arange(d)[None, :], index], axis=1)
        total = jnp.sum(w)
        # no rule fires (an input outside every compact MF's support): fall back to equal weights
        safe = jnp.where(total > 1e-300, total, 1.0)
        return jnp.where(total > 1e-300, w / safe, jnp.full_like(w, 1.0 / w.shape[0]))

    def __call__(self, x) -> Array:
        x = jnp.asarray(x)
        wbar = self.normalised_strengths(x)
        f = self.consequent[:, :-1] @ x + self.consequent[:, -1]
        return jnp.dot(wbar, f)


class ANFISHistory(NamedTuple):
    """Per epoch: training RMSE, checking RMSE (NaN without checking data), step size."""

    train_rmse: np.ndarray
    check_rmse: Optional[np.ndarray]
    step_size: np.ndarray
    best_epoch: int


def _design(model: ANFIS, x):
    """A (N, R (d + 1)) with y = A vec(consequent): the consequents' least-squares problem."""
    wbar = jax.vmap(model.normalised_strengths)(x)  # (N, R)
    xe = jnp.concatenate([x, jnp.ones((x.shape[0], 1), x.dtype)], axis=1)  # (N, d + 1)
    return (wbar[:, :, None] * xe[:, None, :]).reshape(x.shape[0], -1)


def least_squares_consequents(model: ANFIS, x, y) -> ANFIS:
    """The forward half of the hybrid rule: consequents by least squares, premises fixed."""
    A = _design(model, x)
    theta, *_ = jnp.linalg.lstsq(A, y)
    return eqx.tree_at(lambda m: m.consequent, model, theta.reshape(model.consequent.shape))


def _rmse(model, x, y):
    return jnp.sqrt(jnp.mean((jax.vmap(model)(x) - y) ** 2))


def _adapt_step(step, errors, increase, decrease):
    """Jang's rules on the last five errors (oldest first)."""
    d = jnp.diff(errors)  # four successive changes
    four_reductions = jnp.all(d < 0)
    alternating = (d[0] > 0) & (d[1] < 0) & (d[2] > 0) & (d[3] < 0)
    return jnp.where(four_reductions, step * increase, jnp.where(alternating, step * decrease, step))


def initial_anfis(x, mf: str, n_mfs: int, key=None) -> ANFIS:
    """The grid-partition ANFIS `genfis1` would start from on data x (N, d): n_mfs functions
    per input evenly over each input's range, zero consequents; a `key` jitters the centres by
    up to 10 % of their spacing (for multi-start studies)."""
    x = np.asarray(x, dtype=float)
    premise = jnp.stack([initial_params(mf, x[:, i].min(), x[:, i].max(), n_mfs) for i in range(x.shape[1])])
    if key is not None:
        span = (x.max(axis=0) - x.min(axis=0)) / max(n_mfs - 1, 1)
        shift = jax.random.uniform(key, premise.shape[:2], minval=-0.1, maxval=0.1) * span[:, None]
        shift = jnp.broadcast_to(shift[..., None], premise.shape)
        premise = premise + jnp.where(_location_mask(mf), shift, 0.0)
    R = n_mfs ** x.shape[1]
    return ANFIS(premise=premise, consequent=jnp.zeros((R, x.shape[1] + 1)), mf=mf)


def _location_mask(mf):
    """Which parameters are positions (shifted with the centre) rather than widths/slopes."""
    return jnp.asarray({"gaussmf": [0, 1], "gauss2mf": [0, 1, 0, 1], "gbellmf": [0, 0, 1],
                        "trimf": [1, 1, 1], "trapmf": [1, 1, 1, 1], "pimf": [1, 1, 1, 1],
                        "dsigmf": [0, 1, 0, 1], "psigmf": [0, 1, 0, 1]}[mf], dtype=bool)


def _validate(owner, x, y, name):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or y.ndim != 1 or x.shape[0] != y.shape[0] or x.shape[0] < 2:
        raise ValueError(f"{owner}: parameters {name} must be x (N, n_inputs) and y (N,) with the "
                         f"same N >= 2, got shapes {np.shape(x)} and {np.shape(y)}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{owner}: parameters {name} must be finite")
    return x, y


@eqx.filter_jit
def _train(model, x, y, xc, yc, epochs, step_size, increase, decrease, freeze_premise):
    def epoch(carry, _):
        model, step, errors, best, best_score = carry
        model = least_squares_consequents(model, x, y)
        err = _rmse(model, x, y)
        check = _rmse(model, xc, yc) if xc is not None else jnp.nan
        score = check if xc is not None else err
        better = score < best_score
        best = jax.tree_util.tree_map(lambda new, old: jnp.where(better, new, old), model, best)
        best_score = jnp.where(better, score, best_score)
        grad = jax.grad(lambda p: jnp.sum((jax.vmap(eqx.tree_at(lambda m: m.premise, model, p))(x) - y) ** 2))(model.premise)
        norm = jnp.sqrt(jnp.sum(grad**2))
        direction = jnp.where(norm > 0, grad / jnp.where(norm > 0, norm, 1.0), 0.0)
        premise = model.premise - (0.0 if freeze_premise else step) * direction
        if model.mf in _ORDERED:
            premise = jnp.sort(premise, axis=-1)
        model = eqx.tree_at(lambda m: m.premise, model, premise)
        errors = jnp.concatenate([errors[1:], err[None]])
        step_next = jnp.where(jnp.all(jnp.isfinite(errors)), _adapt_step(step, errors, increase, decrease), step)
        return (model, step_next, errors, best, best_score), (err, check, step)

    errors0 = jnp.full((5,), jnp.inf)
    carry0 = (model, jnp.asarray(step_size, float), errors0, model, jnp.asarray(jnp.inf))
    (_, _, _, best, _), (train, check, steps) = jax.lax.scan(epoch, carry0, None, length=epochs)
    return best, train, check, steps


def fit_anfis(x, y, mf: str = "gauss2mf", n_mfs: int = 10, epochs: int = 300, key=None, *,
              check=None, step_size: float = 0.01, increase: float = 1.1, decrease: float = 0.9,
              train_premise: bool = True):
    """Train an ANFIS on x (N, n_inputs), y (N,) by hybrid learning -> (model, history).

    mf: one of `MEMBERSHIP_FUNCTIONS` (n_mfs per input, grid partition); epochs: hybrid
    epochs; key: None for the `genfis1` grid, or a key jittering it (`initial_anfis`);
    check: optional (x_check, y_check), whose RMSE picks the returned epoch;
    train_premise=False keeps the premises at their initial grid (least squares only).
    """
    owner = "networks.fit_anfis"
    if mf not in MEMBERSHIP_FUNCTIONS:
        raise ValueError(f"{owner}: parameter 'mf' must be one of {list(MEMBERSHIP_FUNCTIONS)}, got {mf!r}")
    for name, value, low in (("n_mfs", n_mfs, 2), ("epochs", epochs, 1)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < low:
            raise ValueError(f"{owner}: parameter {name!r} must be an integer >= {low}, got {value!r}")
    if not (np.isfinite(step_size) and step_size > 0):
        raise ValueError(f"{owner}: parameter 'step_size' must be > 0, got {step_size!r}")
    x, y = _validate(owner, x, y, "'x', 'y'")
    xc = yc = None
    if check is not None:
        try:
            xc, yc = check
        except (TypeError, ValueError):
            raise ValueError(f"{owner}: parameter 'check' must be a pair (x_check, y_check)") from None
        xc, yc = _validate(owner, xc, yc, "'check'")
        if xc.shape[1] != x.shape[1]:
            raise ValueError(f"{owner}: 'check' has {xc.shape[1]} inputs, x has {x.shape[1]}")
        xc, yc = jnp.asarray(xc), jnp.asarray(yc)
    if n_mfs ** x.shape[1] > 10_000:
        raise ValueError(f"{owner}: {n_mfs}^{x.shape[1]} grid rules is too many; use fewer MFs")
    model = initial_anfis(x, mf, int(n_mfs), key)
    best, train, checks, steps = _train(model, jnp.asarray(x), jnp.asarray(y), xc, yc, int(epochs),
                                        float(step_size), float(increase), float(decrease),
                                        not train_premise)
    train, checks = np.asarray(train), np.asarray(checks)
    history = ANFISHistory(train_rmse=train, check_rmse=checks if check is not None else None,
                           step_size=np.asarray(steps),
                           best_epoch=int(np.argmin(checks if check is not None else train)))
    return best, history


__all__ = ["ANFIS", "ANFISHistory", "fit_anfis", "initial_anfis", "least_squares_consequents", "N_PARAMS"]
