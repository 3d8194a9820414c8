"""Reference pairing and the dt rule of the controller, without ROS."""

import random

from cnf_fuzzy_ros.safety.reference_buffer import ReferenceBuffer, step_dt
import pytest

MS = 1_000_000   # [ns]


def point(value):
    """Return (q, qdot, qddot) of one joint at rest at ``value``."""
    return (value,), (0.0,), (0.0,)


def test_a_window_replaces_every_stored_point_at_or_after_its_first_point():
    buffer = ReferenceBuffer(lockstep=False)
    buffer.add_window([k * MS for k in range(0, 10)], [f'old{k}' for k in range(0, 10)])
    buffer.add_window([k * MS for k in range(4, 7)], [f'new{k}' for k in range(4, 7)])
    # the old points 4..9 are gone, those before the new window's start stay
    assert buffer.stamps == [k * MS for k in range(0, 7)]
    assert buffer.points == [f'old{k}' for k in range(4)] + [f'new{k}' for k in range(4, 7)]
    # a window that starts between two stored points cuts at its start too
    buffer.add_window([int(2.5 * MS), 3 * MS], ['a', 'b'])
    assert buffer.stamps == [0, MS, 2 * MS, int(2.5 * MS), 3 * MS]
    assert buffer.points[-2:] == ['a', 'b']


def test_windows_agree_with_a_replace_from_the_start_oracle():
    """Oracle: a dict of every point, cleared from each window's start, by a scan."""
    rng = random.Random(3)
    buffer = ReferenceBuffer(lockstep=False, capacity=10_000)
    expected = {}
    for n in range(300):
        start = rng.randrange(0, 500)
        stamps = [(start + i * rng.randrange(1, 4)) * MS for i in range(rng.randrange(1, 12))]
        stamps = sorted(set(stamps))
        expected = {s: p for s, p in expected.items() if s < stamps[0]}
        expected.update({s: (n, s) for s in stamps})
        buffer.add_window(stamps, [(n, s) for s in stamps])
        assert buffer.stamps == sorted(expected)
        assert buffer.points == [expected[s] for s in sorted(expected)]


def test_a_point_at_the_state_stamp_is_returned_as_stored():
    buffer = ReferenceBuffer(lockstep=True)
    stored = ((0.1, 0.2), (0.3, 0.4), (0.5, 0.6))
    buffer.add_window([0, 10 * MS], [point(1.0), stored])
    assert buffer.at(10 * MS) is stored


def test_a_long_window_is_kept_whole_beyond_the_capacity():
    buffer = ReferenceBuffer(lockstep=True, capacity=4)
    buffer.add_window([k * MS for k in range(10)], list(range(10)))
    assert len(buffer) == 10
    buffer.add_window([k * MS for k in range(10, 13)], [10, 11, 12])
    # 13 points, more than max(capacity 4, 2 x 3): the oldest go down to 6
    assert buffer.points == list(range(7, 13))


def test_single_points_in_lockstep_wait_until_a_point_at_or_after_the_state_is_known():
    buffer = ReferenceBuffer(lockstep=True)
    assert buffer.at(0) is None
    buffer.add(0, point(0.0))
    assert buffer.at(0) == point(0.0)
    assert buffer.at(1 * MS) is None          # a point for (0, 1 ms] may still come
    buffer.add(2 * MS, point(2.0))
    q, qdot, _ = buffer.at(1 * MS)            # between two streamed points: the quintic
    assert q == pytest.approx((1.0,)) and qdot[0] > 0.0
    assert buffer.at(2 * MS) == point(2.0)


def test_single_points_in_realtime_hold_the_newest_point_when_no_later_one_is_known():
    buffer = ReferenceBuffer(lockstep=False)
    assert buffer.at(5 * MS) is None
    buffer.add(1 * MS, point(1.0))
    buffer.add(3 * MS, point(3.0))
    assert buffer.at(10 * MS) == point(3.0)   # no later point: hold the newest
    buffer.add(20 * MS, point(20.0))
    s = 7 / 17   # rest to rest from 3 to 20: the smoothstep 10 s^3 - 15 s^4 + 6 s^5
    smoothstep = 10 * s**3 - 15 * s**4 + 6 * s**5
    assert buffer.at(10 * MS)[0] == pytest.approx((3.0 + 17.0 * smoothstep,))
    early = ReferenceBuffer(lockstep=False)   # every point is later than the state
    early.add(7 * MS, point(7.0))
    assert early.at(1 * MS) == point(7.0)


def test_a_single_point_replaces_the_later_points_of_a_window():
    """Take a MoveIt Servo style point after a window: it wins from its time on."""
    buffer = ReferenceBuffer(lockstep=False)
    buffer.add_window([k * MS for k in range(5)], [point(float(k)) for k in range(5)])
    buffer.add(2 * MS, point(-1.0))
    assert buffer.stamps == [0, MS, 2 * MS]
    assert buffer.at(4 * MS) == point(-1.0)


def test_pairing_prunes_the_points_before_the_interval_that_applies():
    buffer = ReferenceBuffer(lockstep=True)
    buffer.add_window([k * MS for k in range(6)], [point(float(k)) for k in range(6)])
    assert buffer.at(3 * MS) == point(3.0)
    assert buffer.stamps == [3 * MS, 4 * MS, 5 * MS]
    assert buffer.at(3 * MS) == point(3.0)    # the applying point itself stays
    buffer.at(int(4.5 * MS))
    assert buffer.stamps == [4 * MS, 5 * MS]  # the bracketing pair stays


def test_clear_forgets_every_point_for_a_restarted_timeline():
    buffer = ReferenceBuffer(lockstep=True)
    buffer.add_window([k * MS for k in range(10, 15)], list(range(10, 15)))
    buffer.clear()
    assert len(buffer) == 0 and buffer.at(12 * MS) is None
    buffer.add(0, 'restart')                  # an older stamp after the restart
    assert buffer.at(0) == 'restart'


@pytest.mark.parametrize('gap_ns, expected', [
    (None, 0.001),                 # the first step
    (0, 0.001),                    # not after the previous state
    (-MS, 0.001),
    (1, 1e-9),                     # just inside (0, ...]
    (MS, 0.001),
    (4 * MS, 0.004),               # a lost state: the real elapsed time
    (10 * MS, 0.010),              # exactly 10 / rate: still the stamp difference
    (10 * MS + 1, 0.001),          # beyond: a gap, the nominal period
    (5_000 * MS, 0.001),
])
def test_dt_is_the_stamp_difference_within_ten_periods(gap_ns, expected):
    nominal = 1.0 / 1000.0
    last = 7_000 * MS
    stamp = last + (gap_ns or 0)
    dt = step_dt(stamp, None if gap_ns is None else last, nominal)
    assert dt == pytest.approx(expected, rel=1e-12, abs=0.0)


def test_dt_limit_follows_the_control_rate():
    # 250 Hz: 10 periods are 40 ms
    assert step_dt(40 * MS, 0, 0.004) == pytest.approx(0.040)
    assert step_dt(41 * MS, 0, 0.004) == pytest.approx(0.004)
