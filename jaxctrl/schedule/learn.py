"""From a data set to scheduled controllers: training (Tables 2.6.1, 3.3.1), the test-level
comparison (Tables 3.4.6, 3.5.5) and its ANOVA (Fig 3.15).

- `train_anfis(ds, mf, ...)`: one ANFIS per gain (MATLAB's anfis is single-output), input the
  level, on the training rows; `train_mlp(ds, ...)`: one `fitnet`-style MLP for all the gains.
- `scheduled(ds, models, scenario)`: the data set's controller (its fixed gains) as a
  `controllers.Scheduled` of the trained models.
- `cost_at(controller, scenario, levels, ds)`: J of fresh rollouts of a Scheduled controller at
  levels (one vmapped call), with the data set's cost and options (the cost PSO minimised).
- `compare(ds, scheduled_by_name, scenario)`: per test level the PSO gains and J beside each
  scheduled controller's gains and J.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import controllers as _controllers
from .. import networks as _networks
from .. import scenarios as _scenarios
from .. import tune as _tune
from .dataset import Dataset

_OBJECTIVE_OPTIONS = ("uncertainty", "n_uncertain", "save_every", "solver", "seed", "aggregate")


def scenario_of(ds: Dataset):
    """The data set's scenario, rebuilt from its provenance."""
    p = ds.provenance
    return _scenarios.make(p["scenario"], t1=p["t1"], dt=p["dt"])


def _targets(train, log):
    if log and not np.all(train.gains > 0):
        raise ValueError("schedule: log=True needs positive gains in the data set")
    return np.log(train.gains) if log else train.gains


def train_anfis(ds: Dataset, mf: str = "gauss2mf", n_mfs: int = 10, epochs: int = 300, key=None,
                log: bool = True):
    """({gain: model}, {gain: training RMSE in natural units}) on the training rows of `ds`.

    log=True (default) fits log(gain) and schedules exp(ANFIS(level)) (`networks.ExpOutput`):
    a positive gain stays positive however the model extrapolates, and gains spanning decades
    are fitted with equal relative weight. log=False fits the natural values as MATLAB's
    anfis does (the thesis); a gain the model takes below zero is then floored by `Scheduled`.
    """
    train = ds.train
    x = train.levels[:, None]
    targets = _targets(train, log)
    models, rmse = {}, {}
    for j, gain in enumerate(ds.params):
        model, _ = _networks.fit_anfis(x, targets[:, j], mf=mf, n_mfs=n_mfs, epochs=epochs, key=key)
        model = _networks.ExpOutput(model) if log else model
        fit = np.asarray(jax.vmap(model)(jnp.asarray(x)))
        models[gain] = model
        rmse[gain] = float(np.sqrt(np.mean((fit - train.gains[:, j]) ** 2)))
    return models, rmse


def train_mlp(ds: Dataset, hidden: int = 10, key=None, n_inits: int = 4, max_epochs: int = 1000,
              log: bool = False):
    """(MLP level -> all gains, {gain: training RMSE in natural units}) on the training rows.

    Natural values by default, as the thesis's `fitnet` (its [-1, 1] output scaling already
    spans the gains' range; in log space the 0 % level, where any gain is optimal and PSO
    returns the lower bound, dominates the fit). `log=True` as in `train_anfis`."""
    train = ds.train
    model, _ = _networks.fit_mlp(train.levels, _targets(train, log), hidden=hidden, key=key,
                                 n_inits=n_inits, max_epochs=max_epochs)
    model = _networks.ExpOutput(model) if log else model
    predicted = np.asarray(jax.vmap(model)(jnp.asarray(train.levels)))
    rmse = {g: float(np.sqrt(np.mean((predicted[:, j] - train.gains[:, j]) ** 2)))
            for j, g in enumerate(ds.params)}
    return model, rmse


def base_controller(ds: Dataset, scenario=None):
    """The data set's controller with its fixed gains (the tuned ones at their defaults)."""
    scenario = scenario_of(ds) if scenario is None else scenario
    fixed = {g: np.asarray(v) for g, v in ds.provenance["fixed_gains"].items()}
    return _controllers.make(ds.provenance["controller"], scenario.plant, **fixed)


def scheduled(ds: Dataset, models, scenario=None, level: float = 0.0):
    """`controllers.Scheduled` of the data set's controller: models {gain: model} (one per
    gain) or one model returning every gain."""
    base = base_controller(ds, scenario)
    if isinstance(models, dict):
        models = tuple(models[g] for g in ds.params)
    return _controllers.Scheduled(base, models, ds.params, level=level)


def _options(ds: Dataset) -> dict:
    saved = ds.provenance.get("options", {})
    return {k: saved[k] for k in _OBJECTIVE_OPTIONS if k in saved}


def _level_costs(controller, scenario, ds: Dataset):
    """A compiled levels (L,) -> J (L,) of the Scheduled `controller`, each level's rollout with
    the step at that level and the controller scheduled at it, the data set's cost and options
    (the cost its PSO rows minimised): one compilation for every level."""
    if not isinstance(controller, _controllers.Scheduled):
        raise ValueError("schedule.cost_at: the controller must be a controllers.Scheduled")
    base = _tune.objective(scenario, controller, {"level": lambda c: c.level},
                           cost=ds.provenance.get("cost", "iste"), disturbance_levels=[0.0],
                           bounds={"level": (-1.0, 1e6)}, **_options(ds))
    shape = base.scenarios.disturbance.magnitude.shape  # (n_scenarios, n_dof)

    def one(level):
        magnitude = jnp.full(shape, 0.01 * level * scenario.max_torque)
        obj = eqx.tree_at(lambda o: o.scenarios.disturbance.magnitude, base, magnitude)
        return obj(jnp.atleast_1d(level))

    return jax.jit(jax.vmap(one))


def cost_at(controller, scenario, level, ds: Dataset):
    """J of the Scheduled `controller` scheduled at and disturbed by `level` (a number, or an
    array of levels evaluated in one vmapped call)."""
    levels = jnp.atleast_1d(jnp.asarray(level, dtype=float))
    costs = np.asarray(_level_costs(controller, scenario, ds)(levels))
    return float(costs[0]) if np.ndim(level) == 0 else costs


def compare(ds: Dataset, controllers: dict, scenario=None) -> list[dict]:
    """Rows per test level: level, the PSO gains and J, and per scheduled controller (name ->
    `Scheduled`) its gains at the level and J of a fresh rollout."""
    scenario = scenario_of(ds) if scenario is None else scenario
    held = ds.held_out
    costs = {name: cost_at(ctrl, scenario, held.levels, ds) for name, ctrl in controllers.items()}
    rows = []
    for i, level in enumerate(held.levels):
        row = dict(level=float(level), pso=dict(zip(ds.params, held.gains[i].tolist())),
                   J_pso=float(held.cost[i]))
        for name, ctrl in controllers.items():
            row[name] = dict(zip(ds.params, np.asarray(ctrl.at_level(level).scheduled_gains()).tolist()))
            row[f"J_{name}"] = float(costs[name][i])
        rows.append(row)
    return rows


def anova_groups(rows: list[dict], names) -> dict:
    """{group: the J values over the test levels} for `anova1` (PSO and each scheduled law)."""
    groups = {"PSO": [r["J_pso"] for r in rows]}
    for n in names:
        groups[n] = [r[f"J_{n}"] for r in rows]
    return groups
