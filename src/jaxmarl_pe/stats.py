"""Bootstrap intervals: the one definition the evaluator, the studies and the benchmarks report.

Both are 95% percentile bootstrap intervals with `n` resamples drawn from `numpy.random.default_rng(seed)`
(defaults n=10000, seed=0, which every committed result uses), the 2.5th and 97.5th percentiles of the
resampled means (numpy's default linear interpolation). A sample of one value gives (value, value); a
constant sample c gives (c, c) up to the rounding of its mean (exactly where the sum of the copies is exact,
as for c = 0.5).

NumPy only: any module may import this one.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bootstrap_ci", "bootstrap_diff_ci"]


def _resampled_means(rng: np.random.Generator, values, n: int) -> np.ndarray:
    """[n] means of `values` [S] resampled with replacement (one `rng.integers` draw of shape [n, S])."""
    values = np.asarray(values, float)
    return values[rng.integers(0, len(values), (n, len(values)))].mean(axis=1)


def _interval(means: np.ndarray) -> tuple[float, float]:
    """(2.5th, 97.5th) percentile of the resampled statistic."""
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def bootstrap_ci(values, n: int = 10000, seed: int = 0) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean. values: [S] (e.g. one per seed) -> (low, high).

    For a paired difference (seed k against seed k), pass `a - b`."""
    return _interval(_resampled_means(np.random.default_rng(seed), values, n))


def bootstrap_diff_ci(a, b, n: int = 10000, seed: int = 0) -> tuple[float, float]:
    """95% percentile bootstrap interval of mean(a) - mean(b), a [S_a] and b [S_b] independent samples, each
    resampled within itself (a's [n, S_a] draw first, then b's, from one generator) -> (low, high)."""
    rng = np.random.default_rng(seed)
    return _interval(_resampled_means(rng, a, n) - _resampled_means(rng, b, n))
