"""
The bringup's bag: one message per period on every topic.

One lockstep bringup of DURATION s of each of CONTROLLERS, recording, with ``--jobs 2``:
the two runs go at the same time, on the test run's isolated domain and the next one.
The bags are checked by deserializing every message (rosbags), not with the bringup's
own counting; the run JSON's ``bag_counts`` must agree with that.  Runs whose topics
crossed would each record the other's messages too (two per period, stamps doubled),
and their metrics would not be the offline loop's (which one run after the other
equals exactly, test_ros_bringup).

Two controllers: the recorder and the monitor do not know which law runs.  The other
two are recorded by test_urdf_bringup (all four controllers with bags, every period of
every bag counted, ``bag_incomplete`` empty), and cnf_fuzzy_analyze on the bags of all
four by test/unit/test_bag_analyze.py; cnf_af2 has both the CNF term and an adaptive
law, so every metric of the analysis has a value here.
"""

import functools
import glob
import json
import os
import subprocess
import sys

from cnf_fuzzy_ros.apps import analyze
from cnf_fuzzy_ros.control.controllers import CONTROLLERS
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.sim.simulation import simulate
from cnf_fuzzy_ros.wire import topic_contract
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from run_comparison import differing_metrics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DURATION = 3.0
CONTROLLERS_RUN = ('cnf_af2', 'cnf')
#: What a clean shutdown never prints (logging after rclpy's context is gone).
ROSOUT_NOISE = ('Failed to publish log message to rosout', 'context is invalid')
STAMPED = (topic_contract.JOINT_STATES, topic_contract.PLANT_UNCERTAINTY,
           topic_contract.CLOCK, topic_contract.JOINT_REFERENCE)


@pytest.fixture(scope='module')
def bringup(tmp_path_factory, ros_env):
    """Run the bringup for CONTROLLERS_RUN, 2 at a time, with bags; return (root, JSON, stderr)."""
    root = tmp_path_factory.mktemp('bringup')
    out_json = root / 'bringup.json'
    command = [sys.executable, '-m', 'cnf_fuzzy_ros.apps.bringup', '--duration', str(DURATION),
               '--controller', ','.join(CONTROLLERS_RUN), '--jobs', '2', '--mode', 'lockstep',
               '--json', str(out_json), '--out', str(root / 'out'), '--bag', str(root / 'bags')]
    proc = subprocess.run(command, env=ros_env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root, json.loads(out_json.read_text()), proc.stderr


def _bag_of(entry):
    assert os.path.isdir(entry['bag']), entry['bag']
    return entry['bag']


@functools.lru_cache(maxsize=None)
def messages_per_topic(bag):
    """
    Count each topic of ``bag`` by deserializing every message.

    Returns {topic: (messages, sorted distinct stamps [ns])}: header / clock stamps on
    the stamped topics, the answered state's stamp for the internals, none for commands.
    """
    ts = get_typestore(Stores.ROS2_JAZZY)
    found = {}
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            message = ts.deserialize_cdr(raw, connection.msgtype)
            if connection.topic == topic_contract.CLOCK:
                stamp = message.clock
            elif connection.topic in STAMPED:
                stamp = message.header.stamp
            else:
                stamp = None
            if stamp is not None:
                key = stamp.sec * 1_000_000_000 + stamp.nanosec
            elif connection.topic == topic_contract.CONTROLLER_INTERNALS:
                key = int(message.data[0]) * 1_000_000_000 + int(message.data[1])
            else:
                key = None
            count, stamps = found.get(connection.topic, (0, set()))
            if key is not None:
                stamps.add(key)
            found[connection.topic] = (count + 1, stamps)
    return {topic: (count, sorted(stamps)) for topic, (count, stamps) in found.items()}


def test_each_run_has_a_bag(bringup):
    _, document, _ = bringup
    assert set(CONTROLLERS_RUN) <= set(CONTROLLERS)
    assert [e['controller'] for e in document['runs']] == list(CONTROLLERS_RUN)
    for entry in document['runs']:
        assert entry['status'] == 'ok'
        _bag_of(entry)
    assert len({entry['bag'] for entry in document['runs']}) == len(CONTROLLERS_RUN)


def test_concurrent_runs_are_on_domains_of_their_own(bringup, ros_domain_id):
    _, document, _ = bringup
    domains = sorted(entry['transport']['domain_id'] for entry in document['runs'])
    assert domains == [ros_domain_id, ros_domain_id + 1]


def test_concurrent_runs_equal_the_offline_loop_exactly(bringup):
    """Lockstep is deterministic: a run beside another gives the offline metrics to 1e-9."""
    _, document, _ = bringup
    cfg = make_config()
    for entry in document['runs']:
        offline = simulate(cfg, entry['controller'], duration=DURATION).summary(cfg)
        differing = differing_metrics(entry['metrics'], offline['metrics'])
        assert not differing, (entry['controller'], differing)


def _period_and_count():
    """Return the control period [ns] and the periods of one run of DURATION."""
    dt_ns = int(round(make_config().dt * 1e9))
    return dt_ns, int(round(DURATION * 1e9 / dt_ns))


def _windows():
    """Return the reference's window period [ns] and its windows in a run of DURATION."""
    dt_ns, periods = _period_and_count()
    window_ns = int(round(1e9 / make_config()['reference.window_rate']))
    # one window per window period of simulated time, stamped 0 .. <= t_{N-1}
    return window_ns, (periods - 1) * dt_ns // window_ns + 1


def _clock_ticks():
    """Return /clock's tick period [ns] and its ticks in a run of DURATION."""
    dt_ns, periods = _period_and_count()
    clock_ns = int(round(1e9 / make_config()['simulation.clock_rate']))
    # a tick every clock period of simulated time, stamped 0 .. <= t_{N-1}
    return clock_ns, (periods - 1) * dt_ns // clock_ns + 1


def test_every_topic_of_every_bag_has_one_message_per_period(bringup):
    _, document, _ = bringup
    dt_ns, periods = _period_and_count()
    for entry in document['runs']:
        counted = messages_per_topic(_bag_of(entry))
        name = entry['controller']
        # every topic of the contract; /diagnostics (1 Hz and at each switch) has no rate
        assert set(counted) == set(topic_contract.TOPIC_TYPES)
        for topic, (count, stamps) in counted.items():
            if topic == topic_contract.DIAGNOSTICS:
                continue
            # a re-sent reference window counts once: one per window period is about stamps
            per_period = len(stamps) if topic == topic_contract.JOINT_REFERENCE else count
            step_ns, want = _windows() if topic == topic_contract.JOINT_REFERENCE \
                else _clock_ticks() if topic == topic_contract.CLOCK else (dt_ns, periods)
            assert abs(per_period - want) <= 1, f'{name} {topic}: {per_period} messages'
            if stamps:
                gaps = np.diff(stamps)
                assert stamps[0] == 0 and np.all(gaps == step_ns), \
                    f'{name} {topic}: a period is missing or doubled'


def test_run_json_counts_agree_with_the_bag_and_say_complete(bringup):
    root, document, stderr = bringup
    dt_ns, periods = _period_and_count()
    for entry in document['runs']:
        counted = messages_per_topic(_bag_of(entry))
        counts = entry['bag_counts']
        assert set(counts) == set(counted) - {topic_contract.DIAGNOSTICS}
        for topic in counts:
            messages, stamps = counted[topic]
            recorded = len(stamps) if topic in STAMPED else messages
            assert counts[topic]['messages'] == messages, topic
            assert counts[topic]['recorded'] == recorded, topic
        # the rule: N states, F and steps; the commands add the shutdown zero, the
        # references are one window per window period, /clock one tick per clock period
        assert {t: c['expected'] for t, c in counts.items()} == {
            topic_contract.JOINT_STATES: periods, topic_contract.PLANT_UNCERTAINTY: periods,
            topic_contract.CLOCK: _clock_ticks()[1],
            topic_contract.CONTROLLER_INTERNALS: periods,
            topic_contract.EFFORT_COMMANDS: periods + 1,
            topic_contract.JOINT_REFERENCE: _windows()[1]}
        assert all(c['recorded'] == c['expected'] for c in counts.values()), counts
        assert entry['bag_incomplete'] == []
    assert 'incomplete' not in stderr
    report = (root / 'out' / 'report.md').read_text()
    assert 'Every bag is complete.' in report
    for name in CONTROLLERS_RUN:
        assert f'| {name} | {periods} / {periods} |' in report


def watchdog_switches(bag):
    """
    Oracle: (engagements before the last state, after it) from the bag's /diagnostics.

    Deserialized here with rosbags: an engagement is an input watchdog status of level
    ERROR after one that was not; it is placed by its joint-state stamp.
    """
    ts = get_typestore(Stores.ROS2_JAZZY)
    levels, last_state = [], 0
    with Reader(bag) as reader:
        for connection, _, raw in reader.messages():
            message = ts.deserialize_cdr(raw, connection.msgtype)
            if connection.topic == topic_contract.JOINT_STATES:
                stamp = message.header.stamp
                last_state = max(last_state, stamp.sec * 1_000_000_000 + stamp.nanosec)
            elif connection.topic == topic_contract.DIAGNOSTICS:
                levels += [(int(status.level), {kv.key: kv.value for kv in status.values})
                           for status in message.status
                           if status.name.endswith('input watchdog')]
    rising = [values for (level, values), (before, _) in zip(levels[1:], levels)
              if level == 2 and before != 2]
    stamps = [int(values['joint_state_stamp_ns']) for values in rising]
    return (sum(1 for t in stamps if t < last_state), sum(1 for t in stamps if t >= last_state),
            len(levels))


def test_the_watchdog_statuses_are_recorded_and_reported(bringup):
    """Each bag has the controller's watchdog statuses; the entry and report.md count them."""
    root, document, _ = bringup
    report = (root / 'out' / 'report.md').read_text()
    assert '## Watchdog engagements' in report
    for entry in document['runs']:
        during, after, statuses = watchdog_switches(_bag_of(entry))
        watchdog = entry['watchdog']
        assert statuses > 0 and watchdog['recorded'], watchdog
        # a clean lockstep run: none while the states came; when the plant stops at
        # the end, the watchdog (report only in lockstep) engages after the last state
        assert (watchdog['engagements'], watchdog['after_last_state']) == (during, after)
        assert during == 0 and watchdog['engaged_s'] == 0.0
        assert f"| {entry['label']} | 0 | 0.000 | 0.000 |" in report


def test_node_logs_end_without_rosout_errors(bringup):
    root, document, _ = bringup
    logs = glob.glob(str(root / 'out' / 'logs' / '*' / '*.log'))
    assert len(logs) == 4 * len(document['runs']), logs
    for path in logs:
        with open(path, encoding='utf-8', errors='replace') as stream:
            text = stream.read()
        for noise in ROSOUT_NOISE:
            assert noise not in text, f'{path}:\n{text[-2000:]}'


def test_metrics_from_the_bags_equal_the_bringup_metrics(bringup, tmp_path):
    _, document, _ = bringup
    bags = [_bag_of(entry) for entry in document['runs']]
    assert analyze.main([*bags, '--out', str(tmp_path / 'analysis'),
                         '--json', str(tmp_path / 'bags.json'), '--quiet']) == 0
    from_bags = json.loads((tmp_path / 'bags.json').read_text())['runs']
    for from_bag, printed in zip(from_bags, document['runs']):
        assert from_bag['controller'] == printed['controller']
        assert from_bag['metrics'].keys() == printed['metrics'].keys()
        for key, value in printed['metrics'].items():
            got = from_bag['metrics'][key]
            for a, b in (zip(got, value) if isinstance(value, list) else [(got, value)]):
                assert (a is None) == (b is None), key
                assert b is None or a == pytest.approx(b, rel=1e-9, abs=1e-9), key
