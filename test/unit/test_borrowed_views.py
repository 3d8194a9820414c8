"""sim/borrowed_views.py: a borrowed view is the owner's data, shape and strides."""

import sys

from cnf_fuzzy_ros.sim import loop_kernels
from cnf_fuzzy_ros.sim.borrowed_views import borrowed, borrowed_shaped
from numba import errors, njit
import numpy as np
import pytest


@njit(cache=False)
def _write_through(array, value):
    view = borrowed(array)
    total = 0.0
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            total += view[i, j]
            view[i, j] = value
    return total, view.shape[0], view.shape[1], view.strides[0], view.strides[1]


@njit(cache=False)
def _sum_then_drop(array):
    # the borrowed view is used after the last use of the owner's variable
    view = borrowed(array)
    total = 0.0
    for i in range(view.shape[0]):
        total += view[i]
    return total


def test_borrowed_view_reads_and_writes_the_owners_data():
    owner = np.arange(12.0).reshape(3, 4)
    total, rows, columns, stride0, stride1 = _write_through(owner, -1.0)
    assert total == sum(range(12))
    assert (rows, columns, stride0, stride1) == (3, 4, *owner.strides)
    assert np.all(owner == -1.0)


def test_borrowed_view_of_a_strided_view_keeps_its_strides():
    owner = np.arange(40.0).reshape(5, 8)
    strided = owner[::2, 1::3]                      # not contiguous: layout 'A'
    expected_sum = float(strided.sum())
    untouched = owner.copy()
    untouched[::2, 1::3] = 7.0
    total, rows, columns, stride0, stride1 = _write_through(strided, 7.0)
    assert total == expected_sum
    assert (rows, columns, stride0, stride1) == (*strided.shape, *strided.strides)
    np.testing.assert_array_equal(owner, untouched)  # only the view's entries changed


def test_borrowed_view_leaves_the_owners_reference_count_alone():
    owner = np.linspace(0.0, 1.0, 1001)
    before = sys.getrefcount(owner)
    sequential = 0.0
    for value in owner.tolist():                    # the loop's order of the sum
        sequential += value
    for _ in range(100):
        assert _sum_then_drop(owner) == sequential
    assert sys.getrefcount(owner) == before
    assert owner[-1] == 1.0                         # the data is still the owner's


@njit(cache=False)
def _shaped_sizes(array):
    view = borrowed_shaped(array, (-1, 3))
    total = 0.0
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            total += view[i, j]
    return view.shape[0], view.shape[1], total


def test_borrowed_shaped_gives_the_literal_sizes_and_keeps_minus_one():
    owner = np.arange(15.0).reshape(5, 3)
    assert _shaped_sizes(owner) == (5, 3, float(owner.sum()))


def test_borrowed_shaped_refuses_sizes_that_are_not_literal():
    @njit(cache=False)
    def not_literal(array, rows):
        return borrowed_shaped(array, (rows, 3)).shape[0]
    with pytest.raises(errors.TypingError):
        not_literal(np.zeros((2, 3)), 2)


def test_the_paper_arm_loop_refuses_arrays_of_other_sizes():
    # the loop promises Numba the paper arm's sizes: a 3-joint array never gets in
    n = 3
    with pytest.raises(ValueError, match="paper arm's sizes"):
        loop_kernels.run_paper_arm(
            np.zeros((14, 2 * n)), np.zeros(7), np.zeros(7), np.zeros((4, 1 + 3 * n)),
            np.zeros((0, 2 * n)), np.zeros((4, 20)), np.zeros((6, n)), np.zeros((n, 2 * n)),
            np.zeros((5, n)), np.zeros(5), np.zeros(8, dtype=np.int64), np.zeros(8),
            np.zeros(200), np.zeros((12, n)), 1, 1000000, 0)
