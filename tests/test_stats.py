"""jaxmarl_pe.stats: the bootstrap intervals every report uses, on hand numbers and against a numpy reference
written out here."""

from __future__ import annotations

import numpy as np
import pytest

from jaxmarl_pe import evaluate, stats
from jaxmarl_pe.stats import bootstrap_ci, bootstrap_diff_ci


def _reference(values, n, seed):
    """The percentile bootstrap spelled out: n resamples of S indices from default_rng(seed), their means."""
    rng = np.random.default_rng(seed)
    x = np.asarray(values, float)
    means = np.array([x[rng.integers(0, len(x), len(x))].mean() for _ in range(n)])
    return np.percentile(means, [2.5, 97.5])


@pytest.mark.parametrize("c", [0.5, -3.25, 2.0])
def test_a_constant_sample_gives_its_value(c):
    assert bootstrap_ci([c]) == (c, c)
    assert bootstrap_ci([c] * 4) == (c, c)
    assert bootstrap_diff_ci([c] * 3, [1.0, 1.0]) == (c - 1.0, c - 1.0)


def test_two_values_give_their_range_when_every_mix_is_drawn():
    # [0, 1]: a resample's mean is 0, 0.5 or 1, each end with chance 1/4, so 10000 draws reach both ends
    assert bootstrap_ci([0.0, 1.0]) == (0.0, 1.0)


def test_a_small_sample_matches_the_reference():
    values = [0.2, 0.9, 0.4, 0.7, 0.1]
    low, high = bootstrap_ci(values, n=2000, seed=3)
    # one [n, S] draw of integers gives the same indices as n draws of [S], row by row
    np.testing.assert_allclose([low, high], _reference(values, 2000, 3), rtol=0, atol=1e-15)
    assert 0.1 <= low < np.mean(values) < high <= 0.9


def test_defaults_are_n_10000_seed_0_and_seeded():
    values = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0]
    assert bootstrap_ci(values) == bootstrap_ci(values, n=10000, seed=0) == bootstrap_ci(values)
    assert bootstrap_ci(values, n=50, seed=1) != bootstrap_ci(values, n=50)  # few draws: the seed shows
    assert bootstrap_diff_ci(values, values[:3]) == bootstrap_diff_ci(values, values[:3], n=10000, seed=0)


def test_the_difference_resamples_a_then_b_from_one_generator():
    a, b = [90.0, 92.0, 94.0, 96.0], [50.0, 51.0, 56.0]
    rng = np.random.default_rng(7)
    xa, xb = np.asarray(a), np.asarray(b)
    da = xa[rng.integers(0, 4, (500, 4))].mean(1)
    db = xb[rng.integers(0, 3, (500, 3))].mean(1)
    assert bootstrap_diff_ci(a, b, n=500, seed=7) == tuple(float(q) for q in np.percentile(da - db, [2.5, 97.5]))
    low, high = bootstrap_diff_ci(a, b)
    assert 90.0 - 56.0 <= low < np.mean(a) - np.mean(b) < high <= 96.0 - 50.0


def test_evaluate_re_exports_the_one_definition():
    assert evaluate.bootstrap_ci is stats.bootstrap_ci
