"""report.decimation: every bucket's extremes are kept, in time order, and little else."""

from cnf_fuzzy_ros.report.decimation import min_max_indices, thinned
import numpy as np
import pytest


@pytest.mark.parametrize('n, buckets', [(200_000, 1000), (10_007, 97), (2_003, 1000), (50, 10)])
def test_each_buckets_minimum_and_maximum_survive(n, buckets):
    rng = np.random.default_rng(n)
    y = np.cumsum(rng.normal(size=n)) + 5.0 * np.sign(np.sin(np.arange(n) / 7.0))
    keep = min_max_indices(y, buckets)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == n - 1
    assert len(keep) <= 2 * buckets + 2
    # oracle: a plain loop over windows of the same width
    width = -(-n // buckets) if n > 2 * buckets + 2 else 1
    kept = set(keep.tolist())
    for start in range(0, n, width):
        window = y[start:start + width]
        assert window.min() in y[[i for i in kept if start <= i < start + width]]
        assert window.max() in y[[i for i in kept if start <= i < start + width]]
    assert y[keep].min() == y.min() and y[keep].max() == y.max()


def test_a_short_series_is_kept_whole_and_nan_gaps_stay_visible():
    assert min_max_indices(np.arange(5.0), 10).tolist() == [0, 1, 2, 3, 4]
    y = np.sin(np.arange(100_000) / 100.0)
    y[[10, 50_000, 50_001]] = np.nan
    keep = min_max_indices(y, 100)
    assert {10, 50_000, 50_001} <= set(keep.tolist())
    t, shown = thinned(np.arange(len(y)) * 1e-3, y, 100)
    assert t.dtype == shown.dtype == np.float32 and len(t) == len(keep)
    assert np.isnan(shown).sum() == 3
