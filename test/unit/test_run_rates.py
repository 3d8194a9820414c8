"""bags.completeness at a run's rates: each expected count against a brute-force schedule."""

from cnf_fuzzy_ros.bags.completeness import decimated_count, expected_counts, RunRates
from cnf_fuzzy_ros.bags.completeness import topics_behind
from cnf_fuzzy_ros.core import topic_contract as tc
import pytest

DT_NS = 1_000_000


def _schedule(periods, rates):
    """Every stamp each topic carries in a run, written out period by period."""
    stamps = {tc.JOINT_STATES: [], tc.PLANT_UNCERTAINTY: [], tc.CLOCK: [],
              tc.JOINT_REFERENCE: set()}
    next_window = 0
    if not rates.window_period_ns and periods == 0:
        stamps[tc.JOINT_REFERENCE] = {0}   # the first point goes out before any state
    for k in range(periods):
        t = k * rates.period_ns
        stamps[tc.JOINT_STATES].append(t)
        if rates.decimation and k % rates.decimation == 0:
            stamps[tc.PLANT_UNCERTAINTY].append(t)
        if rates.clock:
            stamps[tc.CLOCK].append(t)
        if rates.window_period_ns and t >= next_window:
            # trajectory_generator: a window at the first clock at or after the last
            # window's time plus the window period
            stamps[tc.JOINT_REFERENCE].add(t)
            next_window = t + rates.window_period_ns
        elif not rates.window_period_ns:                  # single points, one ahead
            stamps[tc.JOINT_REFERENCE] |= {t, t + rates.period_ns}
    return stamps


@pytest.mark.parametrize('periods', [0, 1, 9, 10, 11, 1000, 20000])
@pytest.mark.parametrize('mode, decimation, sim_time, window_rate, window_duration', [
    ('lockstep', 10, False, 20.0, 0.1), ('lockstep', 0, False, 20.0, 0.0),
    ('realtime', 10, False, 20.0, 0.1), ('realtime', 1, True, 30.0, 0.1),
    ('realtime', 0, True, 20.0, 0.0), ('realtime', 7, False, 1000.0, 0.002)])
def test_expected_counts_follow_the_schedule(periods, mode, decimation, sim_time,
                                             window_rate, window_duration):
    rates = RunRates.of_run(mode, DT_NS, decimation, sim_time, window_rate, window_duration)
    schedule = _schedule(periods, rates)
    expected = expected_counts(periods, periods, rates)
    for topic, stamps in schedule.items():
        assert expected[topic] == len(stamps), topic
    diagnostic = len(schedule[tc.PLANT_UNCERTAINTY])
    assert expected[tc.CONTROLLER_INTERNALS] == (periods if mode == 'lockstep' else diagnostic)
    assert expected[tc.EFFORT_COMMANDS] == periods + 1
    # the newest stamps the recorder must report before the nodes stop
    if periods:
        assert rates.last_reference_ns(periods) == max(schedule[tc.JOINT_REFERENCE])
        assert rates.last_diagnostic_ns(periods) == (
            max(schedule[tc.PLANT_UNCERTAINTY]) if diagnostic else None)


def test_lockstep_ignores_the_decimation_and_realtime_without_sim_time_has_no_clock():
    lockstep = RunRates.of_run('lockstep', DT_NS, 0, False, 20.0, 0.1)
    assert (lockstep.decimation, lockstep.clock) == (1, True)
    realtime = RunRates.of_run('realtime', DT_NS, 10, False, 20.0, 0.1)
    assert (realtime.decimation, realtime.clock) == (10, False)
    assert decimated_count(5, 0) == 0 and decimated_count(0, 3) == 0


def test_nothing_due_is_never_behind_and_the_decimated_f_is_judged_by_its_last_stamp():
    periods = 95
    rates = RunRates.of_run('realtime', DT_NS, 10, False, 20.0, 0.1)
    last = (periods - 1) * DT_NS
    done = {tc.JOINT_STATES: (periods, last),
            tc.PLANT_UNCERTAINTY: (10, 90 * DT_NS),   # k = 0, 10, .. 90
            tc.CONTROLLER_INTERNALS: (10, None),
            tc.EFFORT_COMMANDS: (periods, None),
            tc.JOINT_REFERENCE: (2, 50 * DT_NS)}       # windows at 0 and 50 ms
    # no /clock is due: its absence is not a topic behind
    assert topics_behind(done, periods, periods, DT_NS, rates) == []
    short = dict(done, **{tc.PLANT_UNCERTAINTY: (9, 80 * DT_NS)})
    assert topics_behind(short, periods, periods, DT_NS, rates) == [tc.PLANT_UNCERTAINTY]
