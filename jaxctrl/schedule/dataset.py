"""PSO data sets of tuned gains against the disturbance level (§2.6, §3.4), with provenance.

`dataset(scenario, controller, params, levels, ...)` tunes `params` of `controller` on
`scenario` with its step disturbance at every level (% of the scenario's maximum torque), all
levels of a block as one batched computation (`tune_many`: levels x population per
iteration), and returns a `Dataset`: one row per level (the tuned gains and their cost J) and
the provenance (scenario, controller, fixed gains, tuner and settings, seed, budget, bounds,
jaxctrl version). Level i is tuned with key `jax.random.split(jax.random.key(seed), L)[i]`
(L levels, sorted): the same row as `tune.run(tuner, objective_at(level_i), key_i, n_iters)`.

With `checkpoint=PATH`, each finished block of levels is written there (JSON, atomically);
`resume=True` keeps the blocks a previous run finished and tunes only the rest.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import tempfile
import time
from typing import Optional, Sequence

import jax
import numpy as np

from .. import controllers as _controllers
from .. import scenarios as _scenarios
from .. import tune as _tune
from ..scenarios import Scenario
from .batched import tune_many

_FORMAT = "jaxctrl-dataset-1"


@dataclasses.dataclass
class Dataset:
    """Tuned gains per disturbance level: levels (L,), gains (L, d) in the order of `params`,
    cost (L,), test (L,) (held out of training), provenance (dict)."""

    levels: np.ndarray
    params: tuple
    gains: np.ndarray
    cost: np.ndarray
    test: np.ndarray
    provenance: dict

    def column(self, name: str) -> np.ndarray:
        return self.gains[:, self.params.index(name)]

    @property
    def train(self) -> "Dataset":
        return self._subset(~self.test)

    @property
    def held_out(self) -> "Dataset":
        return self._subset(self.test)

    def _subset(self, mask) -> "Dataset":
        return Dataset(self.levels[mask], self.params, self.gains[mask], self.cost[mask],
                       self.test[mask], self.provenance)

    def as_dict(self) -> dict:
        return dict(format=_FORMAT, params=list(self.params), provenance=self.provenance,
                    rows=[dict(level=float(l), test=bool(t), cost=float(c),
                               **{p: float(g) for p, g in zip(self.params, row)})
                          for l, t, c, row in zip(self.levels, self.test, self.cost, self.gains)])

    def save(self, directory: str) -> None:
        """`dataset.json` (rows and provenance) and `dataset.csv` (rows) in `directory`."""
        os.makedirs(directory, exist_ok=True)
        _atomic_write(os.path.join(directory, "dataset.json"), json.dumps(self.as_dict(), indent=1))
        path = os.path.join(directory, "dataset.csv")
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["level", "test", *self.params, "J"])
            for l, t, c, row in zip(self.levels, self.test, self.cost, self.gains):
                writer.writerow([f"{l:.6g}", int(t), *[f"{g:.10g}" for g in row], f"{c:.10g}"])

    @classmethod
    def from_dict(cls, data: dict) -> "Dataset":
        if data.get("format") != _FORMAT:
            raise ValueError("schedule.Dataset: not a jaxctrl data set (format field missing)")
        params = tuple(data["params"])
        rows = data["rows"]
        return cls(levels=np.array([r["level"] for r in rows]), params=params,
                   gains=np.array([[r[p] for p in params] for r in rows]).reshape(len(rows), len(params)),
                   cost=np.array([r["cost"] for r in rows]), test=np.array([r["test"] for r in rows], bool),
                   provenance=data["provenance"])

    @classmethod
    def load(cls, path: str) -> "Dataset":
        with open(path) as fh:
            return cls.from_dict(json.load(fh))


def _atomic_write(path, text):
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide a shared result from its readers
    os.replace(tmp, path)


def objective_at(scenario: Scenario, controller, params, level, **options):
    """The objective `dataset` tunes at one disturbance level."""
    return _tune.objective(scenario, controller, params, disturbance_levels=[float(level)], **options)


def _levels(owner, levels, test_levels):
    train = np.asarray(levels, dtype=float).reshape(-1)
    test = np.asarray(test_levels if test_levels is not None else [], dtype=float).reshape(-1)
    every = np.concatenate([train, test])
    if every.size == 0 or not np.all(np.isfinite(every)) or np.any(every < 0):
        raise ValueError(f"{owner}: parameters 'levels'/'test_levels' must be finite percentages "
                         f">= 0 (at least one), got {every.tolist()}")
    order = np.argsort(every, kind="stable")
    is_test = np.concatenate([np.zeros(train.size, bool), np.ones(test.size, bool)])
    return every[order], is_test[order]


def dataset(scenario, controller: str, params: Sequence[str], levels, *, test_levels=None,
            tuner=None, n_iters: int = 50, seed: int = 0, bounds=None, cost: str = "iste",
            t1: Optional[float] = None, dt: Optional[float] = None, devices: Optional[int] = None,
            block_size: Optional[int] = None, checkpoint: Optional[str] = None,
            resume: bool = False, progress=None, **options) -> Dataset:
    """Tune `params` of `controller` at every level of `levels` (and `test_levels`, marked as
    held out) on `scenario` (a name or a Scenario): one batched computation per block of
    `block_size` levels (default all). tuner: default `tune.PSO(n_particles=30)`; n_iters its
    iterations (budget = population x n_iters evaluations per level). `options` go to
    `tune.objective` (`gains`, `uncertainty`, `n_uncertain`, `save_every`, ...).
    progress: True for a bar, or a function (levels done, iterations done, n_iters)."""
    owner = "schedule.dataset"
    name = scenario if isinstance(scenario, str) else getattr(scenario, "name", "scenario")
    if isinstance(scenario, str):
        kwargs = {k: v for k, v in (("t1", t1), ("dt", dt)) if v is not None}
        scenario = _scenarios.make(scenario, **kwargs)
    elif t1 is not None or dt is not None:
        raise ValueError(f"{owner}: parameters 't1'/'dt' apply to a scenario name; make the Scenario with them")
    if not isinstance(controller, str):
        raise ValueError(f"{owner}: parameter 'controller' must be a registered controller name, got "
                         f"{type(controller).__name__}")
    params = tuple(p.strip() for p in (params.split(",") if isinstance(params, str) else params))
    all_levels, is_test = _levels(owner, levels, test_levels)
    tuner = _tune.PSO(n_particles=30) if tuner is None else tuner
    if not isinstance(n_iters, (int, np.integer)) or n_iters < 1:
        raise ValueError(f"{owner}: parameter 'n_iters' must be an integer >= 1, got {n_iters!r}")
    n_levels = all_levels.size
    block = n_levels if block_size is None else int(block_size)
    if block < 1:
        raise ValueError(f"{owner}: parameter 'block_size' must be >= 1, got {block_size!r}")
    # every objective is built (and validated) before anything compiles
    objectives = [objective_at(scenario, controller, params, l, cost=cost, bounds=bounds, **options)
                  for l in all_levels]
    dim = objectives[0].dim
    keys = jax.random.split(jax.random.key(int(seed)), n_levels)
    gain_set = dict(options.get("controller_options") or {}).get("gains", "default")
    fixed = {g: np.asarray(v).tolist() for g, v in
             {**_controllers.defaults(controller, scenario.plant, gain_set),
              **dict(options.get("gains") or {})}.items()
             if g not in params}
    from .._version import __version__

    provenance = dict(
        scenario=name, t1=float(scenario.t1), dt=float(scenario.dt), controller=controller,
        params=list(params), fixed_gains=fixed, cost=cost if isinstance(cost, str) else repr(cost),
        bounds={p: [float(a), float(b)] for p, a, b in zip(objectives[0].params, np.asarray(objectives[0].lo),
                                                           np.asarray(objectives[0].hi))},
        tuner=repr(tuner), population=int(tuner.population_size(dim)), n_iters=int(n_iters),
        budget_per_level=int(tuner.population_size(dim) * n_iters), seed=int(seed),
        options={k: (v if isinstance(v, (int, float, str, type(None))) else repr(v))
                 for k, v in options.items() if k != "gains"},
        jaxctrl_version=__version__)
    signature = json.dumps(dict(provenance, levels=all_levels.tolist(), test=is_test.tolist()), sort_keys=True)
    previous = {}
    gains = np.full((n_levels, dim), np.nan)
    costs = np.full(n_levels, np.nan)
    done = np.zeros(n_levels, bool)
    if checkpoint and resume and os.path.exists(checkpoint):
        try:
            with open(checkpoint, encoding="utf-8") as fh:
                saved = json.load(fh)
        except (UnicodeDecodeError, json.JSONDecodeError):
            saved = None
        if not isinstance(saved, dict) or not isinstance(saved.get("rows"), dict):
            raise ValueError(f"{owner}: {checkpoint!r} is not a jaxctrl data-set checkpoint; "
                             "remove it or drop resume")
        if saved.get("signature") != signature:
            raise ValueError(f"{owner}: checkpoint {checkpoint!r} belongs to a different data set "
                             "(scenario, controller, levels, tuner or seed differ); remove it or drop resume")
        for i, row in saved["rows"].items():
            gains[int(i)], costs[int(i)], done[int(i)] = row["gains"], row["cost"], True
        previous = saved.get("seconds", {})
    bar = None
    if progress is True or (progress is None and os.isatty(2)):
        from tqdm.auto import tqdm

        bar = tqdm(total=n_levels * int(n_iters), desc="data set", unit="level-it", leave=False)
        bar.update(int(done.sum()) * int(n_iters))
    t_start = time.perf_counter()
    # a resumed data set's seconds include the finished blocks' (kept in the checkpoint)
    compile_s, run_s = previous.get("compile_s", 0.0), previous.get("run_s", 0.0)
    todo = np.flatnonzero(~done)
    for start in range(0, todo.size, block):
        idx = todo[start:start + block]

        def report(it, total, _before=[0]):
            if bar is not None:
                bar.update((it - _before[0]) * idx.size)
                _before[0] = it
            elif callable(progress):
                progress(int(done.sum()), it, total)

        theta, best, _, c_s, r_s = tune_many(tuner, [objectives[i] for i in idx], keys[idx],
                                             int(n_iters), devices=devices,
                                             chunk=max(1, int(n_iters) // 10), progress=report)
        compile_s += c_s
        run_s += r_s
        gains[idx], costs[idx], done[idx] = theta, best, True
        if checkpoint:
            rows = {str(int(i)): dict(gains=gains[i].tolist(), cost=float(costs[i]))
                    for i in np.flatnonzero(done)}
            _atomic_write(checkpoint, json.dumps(dict(signature=signature, rows=rows,
                                                      seconds=dict(compile_s=compile_s, run_s=run_s))))
    if bar is not None:
        bar.close()
    provenance.update(compile_s=compile_s, run_s=run_s,
                      wall_s=previous.get("compile_s", 0.0) + previous.get("run_s", 0.0)
                      + time.perf_counter() - t_start)
    return Dataset(levels=all_levels, params=tuple(objectives[0].params), gains=gains, cost=costs,
                   test=is_test, provenance=provenance)


_CH3_TEST = (1.75, 2.85, 7.55, 9.35, 10.82)
# K_w's box reaches 1e7: with Table 3.4.5's fixed PID gains, rejecting a step of a few % of
# 8000 N m needs K_w ~ 1e5-1e6 in jaxctrl's reading of (3.15) (D K_d^-1 K_w tanh(s / phi))
_CH3_BOUNDS = {"K_w": (1e3, 1e7), "phi": (1e-2, 10.0)}

# Ch 2: [x/10, 10x] around Table 2.7.4's BSMC gains pins lambda1 at its upper bound (43.2)
_CH2_BOUNDS = {"lam1": (0.1, 1000.0), "phi": (1e-3, 1.0), "K_w": (1.0, 1e5)}

_PRINTED = dict(controller_options=dict(gains="thesis"))  # Tables 3.4.5 / 3.5.4's PID gains
THESIS_DATASETS = {
    "chapter2": dict(scenario="single_link_ch2", controller="bsmc", params=("lam1", "phi", "K_w"),
                     levels=tuple(np.linspace(0.0, 50.0, 50).round(6)), test_levels=(),
                     bounds=_CH2_BOUNDS, options=dict(uncertainty=0.1, n_uncertain=1),
                     tables=("2.6.1",)),
    "chapter3": dict(scenario="two_link_ch3", controller="pidsmcb", params=("K_w", "phi"),
                     levels=tuple(np.linspace(0.0, 11.0, 110).round(6)), test_levels=_CH3_TEST,
                     bounds=_CH3_BOUNDS, options=_PRINTED, tables=("3.3.1", "3.4.6")),
    "chapter3_three_link": dict(scenario="three_link_ch3", controller="pidsmcb", params=("K_w", "phi"),
                                levels=tuple(np.linspace(0.0, 11.0, 110).round(6)),
                                test_levels=_CH3_TEST, bounds=_CH3_BOUNDS, options=_PRINTED,
                                tables=("3.5.5",)),
}
"""The thesis's three data sets: Ch 2 (BSMC, 10 % parameter uncertainty, 50 levels over
0..50 %), Ch 3 on the 2-DOF and the 3-DOF arms (PIDSMCB, Tables 3.4.5 / 3.5.4 PID gains fixed,
110 training levels over 0..11 % and the 5 test levels of Table 3.4.6)."""
