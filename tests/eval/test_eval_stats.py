"""Bootstrap CIs and IQM (rliable's conventions)."""

import math

import numpy as np
import pytest

from epsilon_gym.eval import stats


def test_iqm_matches_trimmed_mean():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # drops 1, 2 and 7, 8
    x = np.random.default_rng(1).normal(size=37)
    scipy_stats = pytest.importorskip("scipy.stats")
    assert stats.iqm(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25))
    assert stats.iqm([3.0]) == 3.0 and math.isnan(stats.iqm([]))


def test_bootstrap_ci_covers_the_mean_and_is_seeded():
    x = np.random.default_rng(2).normal(10.0, 2.0, size=50)
    lo, hi = stats.bootstrap_ci(x)
    assert lo < x.mean() < hi
    assert stats.bootstrap_ci(x) == (lo, hi)  # same seed, same interval
    assert stats.bootstrap_ci(x, seed=1) != (lo, hi)
    lo, hi = stats.bootstrap_ci(x, stats.iqm_stat)
    assert lo <= stats.iqm(x) <= hi


def test_bootstrap_ci_narrows_with_more_episodes():
    rng = np.random.default_rng(3)
    widths = []
    for n in (20, 80, 320):
        lo, hi = stats.bootstrap_ci(rng.binomial(1, 0.3, size=n))
        widths.append(hi - lo)
    assert widths[0] > widths[1] > widths[2]
    assert widths[0] / widths[2] == pytest.approx(4.0, rel=0.35)  # ~ 1/sqrt(n)


def test_bootstrap_ci_coverage():
    rng = np.random.default_rng(4)
    hits = 0
    for i in range(100):
        lo, hi = stats.bootstrap_ci(rng.exponential(1.0, size=50), reps=500, seed=i)
        hits += lo <= 1.0 <= hi
    assert hits >= 85  # nominal 95 %


def test_stratified_bootstrap_and_nans():
    a, b = np.zeros(30), np.ones(10)
    assert stats.point_estimate([a, b]) == pytest.approx(0.5)  # mean over groups, not episodes
    lo, hi = stats.stratified_bootstrap_ci([a, b])
    assert lo == pytest.approx(0.5) and hi == pytest.approx(0.5)  # no within-group variance
    assert stats.point_estimate([a, b], stats.iqm_stat, "pool") == 0.0
    assert stats.bootstrap_ci([1.0, np.nan, 3.0, 2.0])[0] >= 1.0
    assert all(math.isnan(v) for v in stats.bootstrap_ci([np.nan]))
    with pytest.raises(ValueError, match="combine"):
        stats.stratified_bootstrap_ci([a], combine="median")
