"""
A bringup run against the offline simulator: every metric to 1e-9, every series exactly.

ROS-free (numpy only), for test_ros_bringup (the paper arm) and test_urdf_bringup (an
arm from its URDF).
"""

import math

import numpy as np


def same_to_1e9(got, expected):
    """
    Return True if two metric values agree to a relative 1e-9 (None and ints exactly).

    Not bit-for-bit: the integrals over t (iae) see t as integer ns stamps on the wire
    and as k * dt offline, which differ in the last bits (2.8053924142856452 against
    ...457 measured).
    """
    if isinstance(expected, list):
        return isinstance(got, list) and len(got) == len(expected) and all(
            same_to_1e9(g, e) for g, e in zip(got, expected))
    if expected is None or isinstance(expected, (bool, int)):
        return got == expected
    return got is not None and math.isclose(got, expected, rel_tol=1e-9, abs_tol=1e-12)


def differing_metrics(got, expected):
    """Return {metric: (got, expected)} of the metrics that are not the same to 1e-9."""
    assert got.keys() == expected.keys(), (sorted(got), sorted(expected))
    return {key: (got[key], value) for key, value in expected.items()
            if not same_to_1e9(got[key], value)}


def assert_series_equal(path, series, name):
    """Assert that the series saved at ``path`` (.npz) equal ``series`` (a RunSeries)."""
    got = np.load(path)
    assert set(got.keys()) >= {'t', 'q', 'qdot', 'q_ref', 'tau', 'uncertainty'}, list(got)
    for key in got.keys():
        expected = np.asarray(getattr(series, key))
        if key == 't':
            # stamps are integer ns on the wire; offline t is k * dt in float
            np.testing.assert_allclose(got[key], expected, rtol=0, atol=1e-9)
        else:
            np.testing.assert_array_equal(got[key], expected, err_msg=f'{name} {key}')
