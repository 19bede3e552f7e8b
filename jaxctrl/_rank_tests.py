"""Rank tests for comparing tuners or controllers over seeds and levels (`jaxctrl.stats`).

Wilcoxon signed-rank (paired x, y; d = x - y, zero differences dropped, |d| ranked with
mid-ranks for ties):

    W+ = sum of the ranks of d > 0,  W- = sum of the ranks of d < 0,  statistic = min(W+, W-)
    p (two-sided) = 2 min(P(W+ <= w), P(W+ >= w)), capped at 1, from
        - the exact null distribution of W+ (every sign pattern of ranks 1..n) when n <= 50
          with no ties and no zeros;
        - every 2^n sign pattern of the observed ranks when there are ties or zeros and n <= 13;
        - else the normal approximation z = (W+ - n(n+1)/4) / sqrt((n(n+1)(2n+1) - sum(t^3 - t)/2) / 24)
    (SciPy's `wilcoxon` defaults: zero_method "wilcox", no continuity correction, method "auto").

Friedman (k groups measured on the same n blocks; ranks within each block, mid-ranks for ties):

    chi2 = (12 / (n k (k+1)) sum_j R_j^2 - 3 n (k+1)) / (1 - sum(t^3 - t) / (n k (k^2 - 1))),
    p = P(chi2_{k-1} > chi2)                                  (SciPy's `friedmanchisquare`).

p-values come from closed forms in NumPy/JAX (`jax.scipy.special.gammaincc`, `math.erfc`):
SciPy is a test-time reference only.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from jax.scipy.special import gammaincc


@dataclasses.dataclass(frozen=True)
class RankTest:
    """A test's statistic and two-sided p-value, the sample size it used and how p was found."""

    statistic: float
    p: float
    n: int
    method: str

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _ranks(a):
    """Mid-ranks (1-based) of a 1-D array, and the sizes of its tie groups."""
    order = np.argsort(a, kind="mergesort")
    ranks = np.empty(a.size)
    sorted_a = a[order]
    ties = []
    i = 0
    while i < a.size:
        j = i
        while j + 1 < a.size and sorted_a[j + 1] == sorted_a[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        ties.append(j - i + 1)
        i = j + 1
    return ranks, np.asarray(ties, dtype=float)


def _exact_wplus_cdf(n):
    """counts[w] = number of sign patterns of ranks 1..n with W+ = w."""
    counts = np.zeros(n * (n + 1) // 2 + 1)
    counts[0] = 1.0
    for r in range(1, n + 1):
        counts[r:] = counts[r:] + counts[:-r].copy()
    return counts


def _finite_1d(owner, name, x):
    a = np.asarray(x, dtype=float).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{owner}: parameter '{name}' must hold finite values")
    return a


def wilcoxon(x, y=None) -> RankTest:
    """The Wilcoxon signed-rank test of paired samples x, y (or of differences x alone),
    two-sided (module doc)."""
    owner = "stats.wilcoxon"
    d = _finite_1d(owner, "x", x)
    if y is not None:
        yy = _finite_1d(owner, "y", y)
        if yy.shape != d.shape:
            raise ValueError(f"{owner}: x and y must be paired (the same length), got {d.size} and {yy.size}")
        d = d - yy
    n_zero = int(np.sum(d == 0))
    d = d[d != 0]
    n = d.size
    if n == 0:
        raise ValueError(f"{owner}: every difference is zero; the test needs a nonzero one")
    ranks, ties = _ranks(np.abs(d))
    w_plus = float(ranks[d > 0].sum())
    w_minus = float(ranks[d < 0].sum())
    has_ties = bool(np.any(ties > 1))
    statistic = min(w_plus, w_minus)
    if n_zero + n <= 50 and not has_ties and n_zero == 0:
        counts = _exact_wplus_cdf(n)
        total = counts.sum()
        w = int(round(w_plus))
        p = 2.0 * min(counts[:w + 1].sum(), counts[w:].sum()) / total
        method = "exact"
    elif n_zero + n <= 13:
        # every sign pattern of the observed ranks (SciPy's permutation test, deterministic here)
        stats = np.array([ranks[np.array(signs, dtype=bool)].sum()
                          for signs in itertools.product((0, 1), repeat=n)])
        tol = 1e-12 * max(1.0, w_plus)
        p = 2.0 * min(np.mean(stats <= w_plus + tol), np.mean(stats >= w_plus - tol))
        method = "permutation"
    else:
        mean = n * (n + 1) / 4.0
        se = math.sqrt((n * (n + 1) * (2 * n + 1) - 0.5 * float(np.sum(ties**3 - ties))) / 24.0)
        z = (w_plus - mean) / se
        p = math.erfc(abs(z) / math.sqrt(2.0))
        method = "asymptotic"
    return RankTest(statistic=statistic, p=float(min(1.0, p)), n=n, method=method)


def friedman(*groups) -> RankTest:
    """The Friedman test of k >= 3 groups measured on the same n >= 2 blocks (group j's i-th
    value is block i's measurement under treatment j; module doc)."""
    owner = "stats.friedman"
    if len(groups) < 3:
        raise ValueError(f"{owner}: needs at least 3 groups, got {len(groups)}")
    arrays = [_finite_1d(owner, f"groups[{j}]", g) for j, g in enumerate(groups)]
    n = arrays[0].size
    if n < 2 or any(a.size != n for a in arrays):
        raise ValueError(f"{owner}: every group must hold the same number (>= 2) of blocks, got "
                         f"{[a.size for a in arrays]}")
    data = np.stack(arrays, axis=1)  # (n blocks, k groups)
    k = data.shape[1]
    rank_sums = np.zeros(k)
    tie_sum = 0.0
    for row in data:
        r, ties = _ranks(row)
        rank_sums += r
        tie_sum += float(np.sum(ties**3 - ties))
    chi2 = 12.0 / (n * k * (k + 1)) * float(np.sum(rank_sums**2)) - 3.0 * n * (k + 1)
    correction = 1.0 - tie_sum / (n * k * (k * k - 1))
    chi2 = chi2 / correction if correction > 0 else np.nan
    p = float(gammaincc(0.5 * (k - 1), 0.5 * chi2)) if np.isfinite(chi2) else np.nan
    return RankTest(statistic=float(chi2), p=p, n=n, method="chi2")
