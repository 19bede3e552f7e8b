"""Learned gain scheduling (§2.6, §3.3-3.5): PSO data sets of tuned gains against the
disturbance level, tuned as one batched computation (`dataset`, `tune_many`), the thesis's
presets (`THESIS_DATASETS`), ANFIS / MLP training and the test-level comparison (`learn`).

    >>> ds = jaxctrl.schedule.dataset("two_link_ch3", "pidsmcb", ["K_w", "phi"],
    ...                               levels=np.linspace(0, 11, 110), n_iters=50)  # doctest: +SKIP
    >>> models, rmse = jaxctrl.schedule.train_anfis(ds, mf="gauss2mf")           # doctest: +SKIP
    >>> ctrl = jaxctrl.schedule.scheduled(ds, models).at_level(7.55)             # doctest: +SKIP
"""

from .batched import tune_many as tune_many
from .dataset import THESIS_DATASETS as THESIS_DATASETS
from .dataset import Dataset as Dataset
from .dataset import dataset as dataset
from .dataset import objective_at as objective_at
from .learn import anova_groups as anova_groups
from .learn import compare as compare
from .learn import cost_at as cost_at
from .learn import scheduled as scheduled
from .learn import train_anfis as train_anfis
from .learn import train_mlp as train_mlp
