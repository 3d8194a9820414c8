"""bags.completeness at a run's rates: each expected count against a brute-force schedule."""

from cnf_fuzzy_ros.bags.completeness import decimated_count, expected_counts, RunRates
from cnf_fuzzy_ros.bags.completeness import topics_behind
from cnf_fuzzy_ros.wire import topic_contract as tc
import pytest

DT_NS = 1_000_000


def _schedule(periods, rates):
    """Every stamp each topic carries in a run, written out period by period."""
    stamps = {tc.JOINT_STATES: [], tc.PLANT_UNCERTAINTY: [], tc.CLOCK: [],
              tc.JOINT_REFERENCE: set()}
    next_window = 0
    if not rates.window_period_ns and periods == 0:
        stamps[tc.JOINT_REFERENCE] = {0}   # the first point goes out before any state
    # the trajectory generator's time steps: each /clock, or each grid period on wall time;
    # single points one ahead of every period (on /clock only with a tick per point: the
    # generator refuses fewer)
    between_ticks = rates.clock_decimation if rates.clock else 1
    for k in range(periods):
        t = k * rates.period_ns
        stamps[tc.JOINT_STATES].append(t)
        if rates.decimation and k % rates.decimation == 0:
            stamps[tc.PLANT_UNCERTAINTY].append(t)
        if not rates.window_period_ns:
            stamps[tc.JOINT_REFERENCE] |= {t, t + rates.period_ns}
        if k % between_ticks:
            continue
        if rates.clock:
            stamps[tc.CLOCK].append(t)
        if rates.window_period_ns and t >= next_window:
            # trajectory_generator: a window at the first clock at or after the last
            # window's time plus the window period
            stamps[tc.JOINT_REFERENCE].add(t)
            next_window = t + rates.window_period_ns
    return stamps


@pytest.mark.parametrize('periods', [0, 1, 9, 10, 11, 1000, 20000])
@pytest.mark.parametrize('mode, decimation, sim_time, window_rate, window_duration, clock', [
    ('lockstep', 10, False, 20.0, 0.1, 1000.0), ('lockstep', 0, False, 20.0, 0.0, 1000.0),
    ('realtime', 10, False, 20.0, 0.1, 1000.0), ('realtime', 1, True, 30.0, 0.1, 1000.0),
    ('realtime', 0, True, 20.0, 0.0, 1000.0), ('realtime', 7, False, 1000.0, 0.002, 1000.0),
    # /clock at a lower rate: the default 100 Hz, and 250 Hz, where 50 ms windows go out
    # every 13 ticks (52 ms) and 30 Hz windows every 9 ticks at 250 Hz
    ('lockstep', 1, False, 20.0, 0.1, 100.0), ('realtime', 10, True, 20.0, 0.1, 100.0),
    ('realtime', 10, False, 20.0, 0.0, 100.0), ('lockstep', 1, False, 20.0, 0.2, 250.0),
    ('realtime', 3, True, 30.0, 0.1, 250.0)])
def test_expected_counts_follow_the_schedule(periods, mode, decimation, sim_time,
                                             window_rate, window_duration, clock):
    rates = RunRates.of_run(mode, DT_NS, decimation, sim_time, window_rate, window_duration,
                            clock_rate=clock)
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
        last_step = max(schedule[tc.CLOCK]) if rates.clock else (periods - 1) * DT_NS
        assert rates.last_tick(periods) * DT_NS == last_step
        assert rates.last_diagnostic_ns(periods) == (
            max(schedule[tc.PLANT_UNCERTAINTY]) if diagnostic else None)


def test_lockstep_ignores_the_decimation_and_realtime_without_sim_time_has_no_clock():
    lockstep = RunRates.of_run('lockstep', DT_NS, 0, False, 20.0, 0.1)
    assert (lockstep.decimation, lockstep.clock) == (1, True)
    realtime = RunRates.of_run('realtime', DT_NS, 10, False, 20.0, 0.1)
    assert (realtime.decimation, realtime.clock) == (10, False)
    assert decimated_count(5, 0) == 0 and decimated_count(0, 3) == 0


@pytest.mark.parametrize('clock, periods_between', [
    (1000.0, 1), (250.0, 4), (100.0, 10), (1.0, 1000)])
def test_the_clock_ticks_every_control_rate_over_clock_rate_periods(clock, periods_between):
    """The default, when not given, is the schema's 100 Hz (every 10th period at 1 kHz)."""
    rates = RunRates.of_run('lockstep', DT_NS, 1, False, 20.0, 0.1, clock_rate=clock)
    assert rates.clock_decimation == periods_between
    assert RunRates.of_run('lockstep', DT_NS, 1, False, 20.0, 0.1).clock_decimation == 10
    # a 20 s run at 1 kHz: the ticks 0, C, 2 C .. <= 19999
    assert expected_counts(20000, 20000, rates)[tc.CLOCK] == len(
        range(0, 20000, periods_between))


def test_the_last_clock_tick_is_what_the_recorder_must_hold():
    rates = RunRates.of_run('lockstep', DT_NS, 1, False, 20.0, 0.1, clock_rate=100.0)
    periods = 95   # ticks at 0, 10, .. 90
    done = {tc.JOINT_STATES: (periods, 94 * DT_NS), tc.PLANT_UNCERTAINTY: (95, 94 * DT_NS),
            tc.CLOCK: (10, 90 * DT_NS), tc.CONTROLLER_INTERNALS: (95, None),
            tc.EFFORT_COMMANDS: (95, None), tc.JOINT_REFERENCE: (2, 50 * DT_NS)}
    assert topics_behind(done, periods, periods, DT_NS, rates) == []
    short = dict(done, **{tc.CLOCK: (9, 80 * DT_NS)})
    assert topics_behind(short, periods, periods, DT_NS, rates) == [tc.CLOCK]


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
