"""snn_rat.analysis.stats against cases with a closed-form answer."""

import math

import numpy as np
import pytest

from snn_rat.analysis.stats import bootstrap_ci, describe, paired, wilcoxon_p


def rng(k=0):
    return np.random.default_rng(k)


def test_a_constant_outcome_has_a_zero_width_interval():
    s = describe([3.0] * 7, rng())
    assert (s.n, s.median, s.mean, s.ci_low, s.ci_high) == (7, 3.0, 3.0, 3.0, 3.0)


def test_missing_values_are_left_out_not_counted():
    s = describe([1.0, math.nan, 3.0, 2.0], rng())
    assert s.n == 3 and s.median == 2.0 and s.mean == 2.0
    assert describe([math.nan], rng()).n == 0 and math.isnan(describe([], rng()).median)


def test_bootstrap_interval_of_a_mean_matches_the_normal_theory():
    # n = 400 draws of N(0, 1): the 95% interval of the mean is mean +- 1.96 / sqrt(n)
    x = rng(1).normal(0.0, 1.0, 400)
    lo, hi = bootstrap_ci(x, rng(2), stat=np.mean)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.08)
    assert (lo + hi) / 2 == pytest.approx(x.mean(), abs=0.1 * half)


def test_bootstrap_interval_of_the_median_of_two_values_spans_them():
    # resamples of {0, 10}: medians 0, 5 or 10 with probabilities 1/4, 1/2, 1/4
    lo, hi = bootstrap_ci([0.0, 10.0], rng())
    assert (lo, hi) == (0.0, 10.0)
    lo, hi = bootstrap_ci([0.0, 10.0], rng(), level=0.4)
    assert (lo, hi) == (5.0, 5.0)


def test_the_same_seed_gives_the_same_interval_and_another_seed_nearly_so():
    x = rng(3).exponential(2.0, 20)
    a, b = describe(x, rng(5)), describe(x, rng(5))
    assert a == b
    c = describe(x, rng(6))
    assert abs(c.ci_low - a.ci_low) < 0.1 * (a.ci_high - a.ci_low)


@pytest.mark.parametrize("n", [5, 10, 20])
def test_wilcoxon_all_differences_one_way_gives_the_exact_two_sided_p(n):
    d = np.arange(1, n + 1, dtype=float)         # no ties: scipy's exact distribution
    assert wilcoxon_p(d) == pytest.approx(2.0 / 2 ** n, rel=1e-9)
    assert wilcoxon_p(-d) == pytest.approx(2.0 / 2 ** n, rel=1e-9)


def test_wilcoxon_symmetric_differences_give_p_one_and_no_difference_gives_nan():
    assert wilcoxon_p([-2.0, -1.0, 1.0, 2.0]) == pytest.approx(1.0)
    assert math.isnan(wilcoxon_p([0.0, 0.0, 0.0]))


def test_paired_shift_is_found_exactly():
    b = rng(4).normal(10.0, 3.0, 12)
    p = paired(b - 2.5 - np.arange(12) * 0.01, b, rng())
    assert p.n == 12 and p.median_difference == pytest.approx(-2.5 - 0.055)
    assert p.ci_low <= p.median_difference <= p.ci_high < 0
    assert p.wilcoxon_p == pytest.approx(2.0 / 2 ** 12, rel=1e-9)


def test_paired_drops_a_pair_with_a_missing_side_and_checks_lengths():
    p = paired([1.0, 2.0, math.nan, 4.0], [0.0, 0.0, 0.0, 0.0], rng())
    assert p.n == 3 and p.median_difference == 2.0
    with pytest.raises(ValueError, match="one value per seed"):
        paired([1.0, 2.0], [1.0], rng())


def test_bad_level_or_resamples_are_refused():
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([1.0, 2.0], rng(), level=1.5)
    with pytest.raises(ValueError, match="resamples"):
        bootstrap_ci([1.0, 2.0], rng(), resamples=0)
