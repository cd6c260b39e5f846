"""Statistics over seeds: a centre, an interval and a paired test.

A claim about learning rests on many seeds of one experiment.  For one outcome ``x``
(one value per seed) :func:`describe` gives the median, the mean and a percentile
bootstrap confidence interval of the median (Efron & Tibshirani 1993, ch. 13): draw
``B`` resamples of ``x`` with replacement, take the median of each, and report the
``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those ``B`` medians.  With
``B = 10,000`` the interval's ends move by well under 1% of its width between streams.

For two phases of the same seeds (test and control) :func:`paired` gives the median of
the paired differences ``d_i = a_i - b_i``, its bootstrap interval, and the two-sided
Wilcoxon signed-rank p-value (``scipy.stats.wilcoxon``; exact for fewer than 50 pairs
without ties, zero differences dropped as Wilcoxon proposed).  With ``n`` pairs that all
differ in the same direction the exact p-value is ``2 / 2^n`` (0.0625 at n = 5, 1.9e-6
at n = 20).

Every random draw comes from the ``numpy.random.Generator`` the caller passes (seeded),
so the same data gives the same interval.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

RESAMPLES = 10_000
LEVEL = 0.95


@dataclass(frozen=True)
class Summary:
    """One outcome over seeds: ``n`` finite values, their median and mean, and the
    bootstrap ``level`` interval of the median ``[ci_low, ci_high]``."""

    n: int
    median: float
    mean: float
    ci_low: float
    ci_high: float
    level: float = LEVEL

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Paired:
    """Paired outcome ``a - b`` over seeds: the median difference with its bootstrap
    interval, and the Wilcoxon signed-rank p-value (NaN when every difference is 0)."""

    n: int
    median_difference: float
    ci_low: float
    ci_high: float
    wilcoxon_p: float
    level: float = LEVEL

    def as_dict(self) -> dict:
        return asdict(self)


def _finite(x) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[np.isfinite(a)]


def bootstrap_ci(x, rng: np.random.Generator, *, stat=np.median, resamples: int = RESAMPLES,
                 level: float = LEVEL) -> tuple[float, float]:
    """Percentile bootstrap interval of ``stat`` (a reducing function with an ``axis``
    argument, default the median) over the finite values of ``x``."""
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1) (got {level})")
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1 (got {resamples})")
    a = _finite(x)
    if a.size == 0:
        return math.nan, math.nan
    idx = rng.integers(0, a.size, size=(resamples, a.size))
    boot = stat(a[idx], axis=1)
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def describe(x, rng: np.random.Generator, *, resamples: int = RESAMPLES, level: float = LEVEL) -> Summary:
    """Median, mean and the bootstrap interval of the median of the finite values of ``x``
    (NaN, e.g. a measure a seed could not give, is left out and not counted in ``n``)."""
    a = _finite(x)
    if a.size == 0:
        return Summary(0, math.nan, math.nan, math.nan, math.nan, level)
    lo, hi = bootstrap_ci(a, rng, resamples=resamples, level=level)
    return Summary(int(a.size), float(np.median(a)), float(a.mean()), lo, hi, level)


def wilcoxon_p(d) -> float:
    """Two-sided Wilcoxon signed-rank p-value of the differences ``d`` (zeros dropped);
    NaN when no difference is left."""
    from scipy.stats import wilcoxon

    a = _finite(d)
    if not np.any(a != 0):
        return math.nan
    return float(wilcoxon(a, zero_method="wilcox", alternative="two-sided").pvalue)


def paired(a, b, rng: np.random.Generator, *, resamples: int = RESAMPLES, level: float = LEVEL) -> Paired:
    """``a`` and ``b`` measured on the same seeds (same order): the median of ``a - b``
    with its bootstrap interval and the Wilcoxon p-value.  Pairs where either value is
    missing (NaN) are left out."""
    a, b = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes need one value per seed on both sides (got {a.size} and {b.size})")
    d = a - b
    d = d[np.isfinite(d)]
    if d.size == 0:
        return Paired(0, math.nan, math.nan, math.nan, math.nan, level)
    lo, hi = bootstrap_ci(d, rng, resamples=resamples, level=level)
    return Paired(int(d.size), float(np.median(d)), lo, hi, wilcoxon_p(d), level)
