"""Statistics of the thesis's comparisons: one-way ANOVA (Fig 3.15, MATLAB `anova1`), and
the rank tests that compare tuners or controllers over seeds and levels (`wilcoxon`,
`friedman`: `jaxctrl._rank_tests`).

    F = (SS_between / (k - 1)) / (SS_within / (N - k)),   p = P(F_{k-1, N-k} > F)

with k groups of N observations in all. The p-value is the regularised incomplete beta
function, p = I_{x}((N - k) / 2, (k - 1) / 2) at x = (N - k) / (N - k + (k - 1) F), in JAX
(`jax.scipy.special.betainc`), so no SciPy is needed at run time.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
from jax.scipy.special import betainc

from ._rank_tests import RankTest as RankTest
from ._rank_tests import friedman as friedman
from ._rank_tests import wilcoxon as wilcoxon


@dataclasses.dataclass(frozen=True)
class Anova:
    """One-way ANOVA: F, p, degrees of freedom, sums of squares and the MATLAB-style table."""

    F: float
    p: float
    df_between: int
    df_within: int
    ss_between: float
    ss_within: float
    group_means: tuple

    @property
    def ms_between(self) -> float:
        return self.ss_between / self.df_between

    @property
    def ms_within(self) -> float:
        return self.ss_within / self.df_within

    @property
    def table(self) -> list[dict]:
        """Rows Source, SS, df, MS, F, Prob>F (MATLAB's `anova1` table)."""
        return [
            dict(Source="Columns", SS=self.ss_between, df=self.df_between, MS=self.ms_between,
                 F=self.F, p=self.p),
            dict(Source="Error", SS=self.ss_within, df=self.df_within, MS=self.ms_within),
            dict(Source="Total", SS=self.ss_between + self.ss_within,
                 df=self.df_between + self.df_within),
        ]

    def as_dict(self) -> dict:
        return dict(F=self.F, p=self.p, df_between=self.df_between, df_within=self.df_within,
                    ss_between=self.ss_between, ss_within=self.ss_within,
                    group_means=list(self.group_means), table=self.table)

    def markdown(self) -> str:
        lines = ["| Source | SS | df | MS | F | Prob>F |", "|---|---|---|---|---|---|"]
        for row in self.table:
            cells = [row["Source"], f"{row['SS']:.4g}", str(row["df"]),
                     f"{row['MS']:.4g}" if "MS" in row else "", f"{row['F']:.4g}" if "F" in row else "",
                     f"{row['p']:.4g}" if "p" in row else ""]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


def f_sf(F, d1, d2):
    """P(X > F) for X ~ F(d1, d2) (the survival function), in JAX."""
    F = jnp.asarray(F, dtype=float)
    x = d2 / (d2 + d1 * F)
    return betainc(0.5 * d2, 0.5 * d1, x)


def median_index(values) -> int:
    """The index of the lower median of `values`, NaN counted as +inf (a run's median seed:
    the one whose result a figure or a table shows)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise ValueError("median_index: parameter 'values' must be a non-empty 1-D sequence, "
                         f"got shape {v.shape}")
    return int(np.argsort(np.where(np.isnan(v), np.inf, v), kind="stable")[(v.size - 1) // 2])


def anova1(*groups) -> Anova:
    """One-way ANOVA of two or more groups of observations (1-D, any lengths >= 1, N > k)."""
    if len(groups) < 2:
        raise ValueError(f"stats.anova1: needs at least 2 groups, got {len(groups)}")
    arrays = []
    for i, g in enumerate(groups):
        a = np.asarray(g, dtype=float).reshape(-1)
        if a.size < 1 or not np.all(np.isfinite(a)):
            raise ValueError(f"stats.anova1: group {i} must hold at least one finite value, got {g!r}")
        arrays.append(a)
    k = len(arrays)
    n = sum(a.size for a in arrays)
    if n <= k:
        raise ValueError(f"stats.anova1: needs more observations ({n}) than groups ({k})")
    grand = np.concatenate(arrays).mean()
    means = [a.mean() for a in arrays]
    ss_between = float(sum(a.size * (m - grand) ** 2 for a, m in zip(arrays, means)))
    ss_within = float(sum(((a - m) ** 2).sum() for a, m in zip(arrays, means)))
    df_b, df_w = k - 1, n - k
    if ss_within == 0.0:
        F = np.inf if ss_between > 0 else np.nan
        p = 0.0 if ss_between > 0 else np.nan
    else:
        F = (ss_between / df_b) / (ss_within / df_w)
        p = float(f_sf(F, df_b, df_w))
    return Anova(F=float(F), p=float(p), df_between=df_b, df_within=df_w, ss_between=ss_between,
                 ss_within=ss_within, group_means=tuple(float(m) for m in means))


def anova_boxplot(groups, labels, ax=None, ylabel="J", title=None):
    """Side-by-side notched box plots of the groups (MATLAB `anova1`'s figure); returns the Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    ax.boxplot([np.asarray(g, float) for g in groups], tick_labels=list(labels), showmeans=True)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    return ax
