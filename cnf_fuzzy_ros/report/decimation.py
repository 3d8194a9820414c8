"""
Series thinned for display: the minimum and the maximum of each pixel bucket.

A 200 s run at 1 kHz has 200 000 samples per curve, a plot a thousand pixels across.
:func:`min_max_indices` splits the samples into ``buckets`` consecutive buckets of
equal count and keeps, in time order, the first and last sample and each
bucket's smallest and largest value: every peak and every chattering band stays as
tall as in the full series, in at most 2 * buckets + 2 samples.  A NaN sample is kept
(it marks a gap), so the thinned curve never hides a missing value.
"""

import numpy as np

__all__ = ['DISPLAY_BUCKETS', 'min_max_indices', 'thinned']

#: Buckets per curve: two samples per pixel on a 1000-pixel-wide plot.
DISPLAY_BUCKETS = 1000


def min_max_indices(y, buckets=DISPLAY_BUCKETS):
    """
    Return the sorted indices of ``y`` kept for display (module docstring).

    The buckets hold ceil(N / buckets) consecutive samples each (the last one the rest);
    fewer than 2 * buckets + 2 samples are all kept.
    """
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n <= 2 * buckets + 2:
        return np.arange(n)
    width = -(-n // buckets)
    rows = -(-n // width)
    nan = np.isnan(y)
    low = np.full(rows * width, np.inf)
    high = np.full(rows * width, -np.inf)
    low[:n] = np.where(nan, np.inf, y)
    high[:n] = np.where(nan, -np.inf, y)
    offsets = np.arange(rows) * width
    lowest = offsets + np.argmin(low.reshape(rows, width), axis=1)
    highest = offsets + np.argmax(high.reshape(rows, width), axis=1)
    keep = np.concatenate([[0, n - 1], lowest, highest, np.flatnonzero(nan)])
    return np.unique(keep[keep < n])


def thinned(t, y, buckets=DISPLAY_BUCKETS):
    """Return (t, y) at :func:`min_max_indices` of ``y``, as float32 (display precision)."""
    keep = min_max_indices(y, buckets)
    return (np.asarray(t, dtype=float)[keep].astype(np.float32),
            np.asarray(y, dtype=float)[keep].astype(np.float32))
