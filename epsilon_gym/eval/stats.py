"""Interval estimates in rliable's conventions, without depending on rliable: ``iqm``,
``bootstrap_ci`` (percentile bootstrap, 95 %) and ``stratified_bootstrap_ci`` (resampling
within each task). Every resampling uses ``numpy.random.default_rng(seed)``; NaNs are dropped
and an empty sample gives NaN. See docs/design/eval.md.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

DEFAULT_REPS = 2000
DEFAULT_SEED = 0
Stat = Callable[[np.ndarray], np.ndarray]  # (reps, n) -> (reps,)


def _clean(x: Sequence[float]) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[~np.isnan(a)]


def mean_stat(samples: np.ndarray) -> np.ndarray:
    """Mean along the last axis."""
    return np.mean(samples, axis=-1)


def iqm_stat(samples: np.ndarray) -> np.ndarray:
    """Interquartile mean along the last axis (25 % trimmed mean, scipy's ``trim_mean``)."""
    n = samples.shape[-1]
    cut = int(0.25 * n)
    s = np.sort(samples, axis=-1)
    return np.mean(s[..., cut:n - cut], axis=-1)


def iqm(x: Sequence[float]) -> float:
    """Interquartile mean of ``x`` (NaN if empty)."""
    a = _clean(x)
    return float(iqm_stat(a)) if a.size else float("nan")


def bootstrap_ci(x: Sequence[float], stat: Stat = mean_stat, reps: int = DEFAULT_REPS,
                 seed: int = DEFAULT_SEED, alpha: float = 0.05) -> tuple[float, float]:
    """Percentile-bootstrap ``1 - alpha`` CI of ``stat`` over the sample ``x``."""
    return stratified_bootstrap_ci([x], stat, reps, seed, alpha, combine="pool")


def stratified_bootstrap_ci(groups: Sequence[Sequence[float]], stat: Stat = mean_stat,
                            reps: int = DEFAULT_REPS, seed: int = DEFAULT_SEED,
                            alpha: float = 0.05, combine: str = "mean") -> tuple[float, float]:
    """Percentile-bootstrap CI, resampling within each group (task).

    ``combine="mean"``: the statistic is the mean over groups of ``stat`` per group (nuPlan's
    final score is the mean over scenarios). ``combine="pool"``: ``stat`` of all groups' resampled
    values pooled (rliable's IQM over runs x tasks).
    """
    arrays = [a for a in (_clean(g) for g in groups) if a.size]
    if not arrays:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    draws = [a[rng.integers(0, a.size, size=(reps, a.size))] for a in arrays]
    if combine == "pool":
        values = stat(np.concatenate(draws, axis=1))
    elif combine == "mean":
        values = np.mean([stat(d) for d in draws], axis=0)
    else:
        raise ValueError(f"combine must be 'mean' or 'pool', not {combine!r}")
    lo, hi = np.percentile(values, [100 * alpha / 2, 100 * (1 - alpha / 2)])
    return float(lo), float(hi)


def point_estimate(groups: Sequence[Sequence[float]], stat: Stat = mean_stat,
                   combine: str = "mean") -> float:
    """The statistic the matching ``stratified_bootstrap_ci`` brackets."""
    arrays = [a for a in (_clean(g) for g in groups) if a.size]
    if not arrays:
        return float("nan")
    if combine == "pool":
        return float(stat(np.concatenate(arrays)))
    return float(np.mean([stat(a) for a in arrays]))
