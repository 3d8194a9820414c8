"""
The watchdog's engagement spans of a bag (bags.watchdog_marks), against oracles.

The spans come from the input watchdog statuses the controller sends on /diagnostics.
The oracles: spans written out by hand for hand-built status sequences; the run lengths
of a per-sample mode series (computed here, not from events); and the stamps of the
states a ROS-free ControllerSession was fed when its watchdog engaged and released.
A bag of an older recorder (no /diagnostics) or controller (no stamp key) still reads,
with the engagements 'not recorded'.
"""

from types import SimpleNamespace

from cnf_fuzzy_ros.bags.run_reading import read_run
from cnf_fuzzy_ros.bags.run_writing import watchdog_messages, write_run_series
from cnf_fuzzy_ros.bags.watchdog_marks import engagement_spans, Span, watchdog_statuses
from cnf_fuzzy_ros.bags.watchdog_marks import watchdog_summary, WatchdogStatus
from cnf_fuzzy_ros.model.robot_model import load_config, make_config
from cnf_fuzzy_ros.safety.controller_session import ControllerSession
from cnf_fuzzy_ros.safety.watchdog import RAMP_KEY, STATE_STAMP_KEY
from cnf_fuzzy_ros.sim.simulation import simulate
from cnf_fuzzy_ros.wire.joint_state_cdr import JointStateFields
import numpy as np
import pytest

MS = 1_000_000


def status(ms, mode, count, ramp=0.2):
    return WatchdogStatus(ms * MS, mode, count, ramp)


def test_hand_built_statuses_give_the_spans_written_out():
    statuses = [status(0, 'waiting', 0), status(5, 'active', 0),
                status(100, 'engaged', 1), status(1000, 'engaged', 1),   # periodic
                status(250, 'resuming', 1),          # released: a 0.2 s blend follows
                status(1500, 'active', 1),
                status(2000, 'engaged', 2), status(2010, 'active', 2),   # no blend: active
                status(3000, 'engaged', 3), status(3100, 'resuming', 3),
                status(3150, 'engaged', 4)]          # engaged again within the blend
    spans = engagement_spans(statuses, end_ns=4000 * MS)
    assert spans == [Span(100 * MS, 250 * MS, 'engaged'), Span(250 * MS, 450 * MS, 'resuming'),
                     Span(2000 * MS, 2010 * MS, 'engaged'),
                     Span(3000 * MS, 3100 * MS, 'engaged'),
                     Span(3100 * MS, 3150 * MS, 'resuming'),
                     Span(3150 * MS, 4000 * MS, 'engaged', released=False)]
    summary = watchdog_summary(spans, 4000 * MS, '/diagnostics')
    assert summary['engagements'] == 4 and summary['after_last_state'] == 0
    assert summary['engaged_s'] == pytest.approx(0.15 + 0.01 + 0.1 + 0.85)
    assert summary['resuming_s'] == pytest.approx(0.2 + 0.05)


def test_a_missed_release_a_lockstep_ramp_and_the_plant_stopping():
    # the count goes 1 -> 2 between two 'engaged' statuses: the release between was lost
    lost = engagement_spans([status(10, 'engaged', 1), status(20, 'engaged', 2),
                             status(30, 'resuming', 2, ramp=0.0)], end_ns=100 * MS)
    assert lost == [Span(10 * MS, 20 * MS, 'engaged'), Span(20 * MS, 30 * MS, 'engaged')]
    # released at a stamp before the engagement (a restarted driver): no length
    assert engagement_spans([status(500, 'engaged', 1), status(3, 'resuming', 1, 0.0)],
                            end_ns=10 * MS) == [Span(500 * MS, 500 * MS, 'engaged')]
    # engaged at the last joint state (the states stopped): not an engagement of the run
    spans = engagement_spans([status(10, 'active', 0), status(90, 'engaged', 1)],
                             end_ns=90 * MS)
    summary = watchdog_summary(spans, 90 * MS, '/diagnostics')
    assert summary['engagements'] == 0 and summary['after_last_state'] == 1
    # a series cut before the release (a divergence): the span ends at the cut
    cut = watchdog_summary(engagement_spans([status(10, 'engaged', 1),
                                             status(50, 'resuming', 1)], 100 * MS),
                           30 * MS, '/diagnostics')
    assert cut['spans'] == [{'start': 0.01, 'end': 0.03, 'mode': 'engaged', 'released': True}]


def run_lengths(stamps, modes):
    """Oracle: (start, end) stamps of each stretch of 'engaged' samples, end = next sample."""
    out, start = [], None
    for k, mode in enumerate(modes):
        if mode == 'engaged' and start is None:
            start = stamps[k]
        elif mode != 'engaged' and start is not None:
            out.append((start, stamps[k]))
            start = None
    if start is not None:
        out.append((start, stamps[-1]))
    return out


def test_the_spans_of_a_mode_series_are_its_engaged_stretches():
    rng = np.random.default_rng(24)
    n = 6000
    modes, mode = [], 'active'
    for _ in range(n):   # a Markov chain: long active stretches, engagements of 1-500 ms
        if mode == 'active' and rng.random() < 0.003:
            mode = 'engaged'
        elif mode == 'engaged' and rng.random() < 0.02:
            mode = 'resuming' if rng.random() < 0.5 else 'active'
        elif mode == 'resuming' and rng.random() < 0.1:
            mode = 'active'
        modes.append(mode)
    stamps = [k * MS for k in range(n)]
    arrays = [message for _, message in watchdog_messages(stamps, modes, resume_ramp=0.0)]
    statuses, seen = watchdog_statuses(arrays)
    assert seen == len(arrays) == len(statuses)
    spans = engagement_spans(statuses, stamps[-1])
    expected = run_lengths(stamps, modes)
    assert len(expected) >= 5
    assert [(s.start_ns, s.end_ns) for s in spans if s.mode == 'engaged'] == expected
    assert not [s for s in spans if s.mode == 'resuming']     # ramp 0: no blend


def test_the_controller_sessions_statuses_place_its_engagement_on_the_state_stamps():
    ramp, timeout = 0.01, 0.05
    cfg = make_config({'simulation.mode': 'realtime', 'control.controller': 'cnf_af2',
                       'watchdog.timeout': timeout, 'watchdog.resume_ramp_time': ramp})
    sent, clock = [], [0.0]
    session = ControllerSession(cfg, lambda level, text, throttle=None: None,
                                lambda: sent.append(session.statuses(clock[0], 'cnf_controller')))
    session.configure(SimpleNamespace(configure=lambda: cfg))
    session.activate()

    def feed(k, now):
        clock[0] = now
        session.core.take_reference(['joint1', 'joint2'],
                                    [(k * MS, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])], now)
        session.take_state(JointStateFields(0, k * MS, ['joint1', 'joint2'], [0.3, 0.2],
                                            [0.0, 0.0], []), now)
        return session.step(now)

    for k in range(14):
        feed(k, k * 1e-3)
    clock[0] = 0.013 + 2 * timeout
    assert session.tick(clock[0]) is not None       # the states stopped after k = 13
    feed(20, 0.2)                                    # fresh again at k = 20
    arrays = [SimpleNamespace(status=[SimpleNamespace(
        name=name, values=[SimpleNamespace(key=key, value=value) for key, value in values])
        for _, name, _, _, values in entries]) for entries in sent]
    statuses, _ = watchdog_statuses(arrays)
    assert dict(sent[-1][0][4])[RAMP_KEY] == '0.01'
    assert engagement_spans(statuses, 30 * MS) == [
        Span(13 * MS, 20 * MS, 'engaged'), Span(20 * MS, 20 * MS + int(ramp * 1e9), 'resuming')]


def test_an_old_bag_reads_with_the_engagements_not_recorded(tmp_path):
    cfg = load_config(None, node='sim')
    series = simulate(cfg, 'cnf', 0.2).series
    write_run_series(tmp_path / 'old', series, cfg.dt, cfg.joints, controller='cnf')
    run = read_run(tmp_path / 'old')
    assert run.watchdog_statuses is None and len(run.series()[0]) == len(series)
    assert run.watchdog(series) == {'recorded': False,
                                    'why': 'the bag has no /diagnostics messages'}
    # an older controller's statuses, without the joint-state stamp
    modes = ['engaged' if 50 <= k < 80 else 'active' for k in range(len(series))]
    write_run_series(tmp_path / 'new', series, cfg.dt, cfg.joints, controller='cnf',
                     watchdog=modes)
    run = read_run(tmp_path / 'new')
    assert run.watchdog(series)['spans'] == [
        {'start': 0.05, 'end': 0.08, 'mode': 'engaged', 'released': True}]
    for status_ in run.watchdog_statuses:
        assert status_.stamp_ns % MS == 0
    arrays = [message for _, message in watchdog_messages(
        [k * MS for k in range(len(series))], modes)]
    for array in arrays:
        array.status[0].values = [kv for kv in array.status[0].values
                                  if kv.key != STATE_STAMP_KEY]
    statuses, seen = watchdog_statuses(arrays)
    assert statuses == [] and seen == len(arrays) > 0
    run.watchdog_statuses, run.watchdog_seen = statuses, seen
    assert run.watchdog(series) == {'recorded': False, 'why': (
        f'{seen} input watchdog statuses on /diagnostics, none with the joint-state stamp '
        '(a controller older than that key)')}
