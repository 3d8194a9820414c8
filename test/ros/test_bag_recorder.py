"""bag_recorder over DDS on the test run's isolated domain: counts, throughput, signals, QoS."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time

from cnf_fuzzy_ros.bags.completeness import bag_counts, incomplete_lines, topic_tally
from cnf_fuzzy_ros.bags.run_reading import open_bag, read_run
from cnf_fuzzy_ros.bags.writer import DEFAULT_TOPICS, recorder_command, RECORDER_TOPICS
from cnf_fuzzy_ros.benchmarks.recorder_stall import own_ports, replaced_ports
from cnf_fuzzy_ros.orchestration.run_plan import extra_specs
import pytest
from ros_isolation import in_process_node
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader
import yaml

pytestmark = pytest.mark.ros

FLUSH_PERIOD = 0.25


def start_recorder(spawn, ros_env, bag, storage='mcap', topics=None, extra=()):
    proc = spawn(recorder_command(bag, topics=topics, storage=storage, extra_ros_args=extra),
                 env=ros_env)
    deadline = time.monotonic() + 30
    while 'recording' not in spawn.read_log(proc):
        assert proc.poll() is None, spawn.read_log(proc)
        assert time.monotonic() < deadline, 'the recorder did not start'
        time.sleep(0.05)
    return proc


def publish_load(ros_env, duration, rate=1000.0):
    """Run the load publisher (every default topic at ``rate``); return its report."""
    proc = subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bag_bench', 'publish',
                           '--duration', str(duration), '--rate', str(rate)],
                          env=ros_env, capture_output=True, text=True, timeout=duration + 90)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def recorder_status(done, timeout=10.0, key='newest_stamp_ns'):
    """
    Return the recorder's newest ~/status as {topic: (messages, the value named ``key``)}.

    Waits until ``done(status)`` holds or ``timeout`` [s] passes.
    """
    from cnf_fuzzy_ros.bags.recording import RECORDER_STATUS
    from cnf_fuzzy_ros.ros.transport import STATUS_QOS
    from diagnostic_msgs.msg import DiagnosticArray
    status = {}

    def on_status(msg):
        status.clear()
        for entry in msg.status:
            fields = {kv.key: kv.value for kv in entry.values}
            status[entry.name] = (int(fields['messages']), fields[key])

    for node, executor in in_process_node('status_reader'):
        node.create_subscription(DiagnosticArray, RECORDER_STATUS, on_status, STATUS_QOS)
        deadline = time.monotonic() + timeout
        while not done(status) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    return status


def stop(spawn, proc, sig=signal.SIGINT, timeout=30):
    spawn.stop(proc, sig)
    code = proc.wait(timeout=timeout)
    return code, spawn.read_log(proc)


def test_recorder_keeps_up_with_1khz_on_every_default_topic(spawn, ros_env, tmp_path):
    """5 s of all six default topics at 1 kHz: every message published is in the bag."""
    bag = tmp_path / 'load'
    recorder = start_recorder(spawn, ros_env, bag)
    report = publish_load(ros_env, 5.0)
    # its progress report, after a flush: what was published, up to the last stamp
    status = recorder_status(lambda s: all(s.get(t, (0,))[0] == 5000 for t in DEFAULT_TOPICS))
    last = str(4999 * 1_000_000)   # the load publisher stamps tick k at k ms
    stamped = ('/joint_states', '/plant_sim/uncertainty', '/joint_reference', '/clock')
    assert {t: status.get(t) for t in DEFAULT_TOPICS} == {
        t: (5000, last if t in stamped else '') for t in DEFAULT_TOPICS}
    # by default /diagnostics too (the watchdog's engagements), which nobody sends here
    assert set(status) == set(RECORDER_TOPICS) and status['/diagnostics'] == (0, '')
    code, log = stop(spawn, recorder)
    assert code == 0, log
    assert report['all_acked'] and report['published'] == dict.fromkeys(DEFAULT_TOPICS, 5000)
    run = read_run(bag)
    assert not run.recovered
    assert {t: run.counts[t] for t in DEFAULT_TOPICS} == report['published']
    for topic in DEFAULT_TOPICS:  # the counts are reported on exit
        assert f'  {topic}: 5000' in log
    series, unmatched = run.series()
    assert unmatched == 0 and len(series) == 5000
    with Reader(bag) as reader:  # closed cleanly: indexed mcap, final metadata
        assert reader.message_count == 30000
        for connection in reader.connections:
            if connection.topic not in DEFAULT_TOPICS:   # /diagnostics: no publisher here
                assert connection.ext.offered_qos_profiles == []
                continue
            (offered,) = connection.ext.offered_qos_profiles
            assert offered.reliability == QosReliability.RELIABLE


SPIN = [sys.executable, '-c', 'while True: pass']
STALL_S = 1.5


def shared_memory_segments(pid):
    """Return the Fast DDS shared-memory files that process ``pid`` has mapped."""
    with open(f'/proc/{pid}/maps') as f:
        return {line.split()[-1] for line in f if '/dev/shm/fastrtps_' in line}


def stalled_recording(spawn, ros_env, bag, recorder_env, stall=STALL_S):
    """
    Record 8 s of 1 kHz load with a ``stall`` s SIGSTOP, both cores held by two spin loops.

    Returns (the publisher's report, the recorder's exit code and log, the shared-memory
    files it had mapped just before the stop, the shared-memory ports it listened on
    then that another file replaced by the end: benchmarks.recorder_stall).
    """
    spinners = [spawn(SPIN, env=ros_env) for _ in range(2)]
    try:
        proc = spawn(recorder_command(bag), env=recorder_env)
        deadline = time.monotonic() + 60
        while 'recording' not in spawn.read_log(proc):
            assert proc.poll() is None, spawn.read_log(proc)
            assert time.monotonic() < deadline, 'the recorder did not start'
            time.sleep(0.05)
        load = subprocess.Popen([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bag_bench',
                                 'publish', '--duration', '8', '--rate', '1000'],
                                env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        try:
            # stop it once the load is being recorded (not while the publisher waits for
            # it); 8 s of load leave a slow machine time to report that first
            recorder_status(lambda s: all(s.get(t, (0,))[0] > 0 for t in DEFAULT_TOPICS),
                            timeout=60.0)
            segments = shared_memory_segments(proc.pid)
            listening = own_ports(proc.pid)
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(stall)
            os.kill(proc.pid, signal.SIGCONT)
            out, err = load.communicate(timeout=120)
            time.sleep(1.0)
            replaced = replaced_ports(listening)
        finally:
            os.kill(proc.pid, signal.SIGCONT)
            if load.poll() is None:
                load.kill()
                load.wait()
    finally:
        for spinner in spinners:
            spawn.stop(spinner, signal.SIGKILL)
            spinner.wait(timeout=10)
    assert load.returncode == 0, err
    time.sleep(0.5)
    code, log = stop(spawn, proc)
    return json.loads(out.strip().splitlines()[-1]), code, log, segments, replaced


@pytest.mark.parametrize('repeat', range(5))
def test_a_stalled_recorder_loses_nothing_on_busy_cores(spawn, ros_env, tmp_path, repeat):
    """
    Stopped (SIGSTOP) 1.5 s under 1 kHz load, both cores busy: every message is in the bag.

    The recorder runs as the bringup starts it (orchestration.run_plan.extra_specs:
    bags.writer.recorder_environment, UDPv4 on the loopback only, docs/bags.md) and maps
    no shared-memory segment, so no shared-memory health check can drop what is sent to
    it.  It says in its closing counts how far it fell behind.  (In one fresh-clone CI
    run a recorder on Fast DDS's default transports got 245 of 8000 messages per topic
    after such a stop; the loss did not reproduce here, see
    benchmarks/recorder_stall.py and docs/benchmarks/recorder_stall.json.)
    """
    (spec,) = extra_specs('cnf_af2', tmp_path / 'unused')
    bag = tmp_path / 'stalled'
    report, code, log, segments, replaced = stalled_recording(spawn, ros_env, bag,
                                                              {**ros_env, **spec.env})
    assert code == 0, log
    assert segments == set(), 'the recorder has a shared-memory transport: ' + str(segments)
    assert replaced == []
    assert report['all_acked'], report
    assert report['published'] == dict.fromkeys(DEFAULT_TOPICS, 8000)
    counts = bag_counts(report['published'], topic_tally(bag))
    assert incomplete_lines(counts) == []
    counts = read_run(bag).counts
    for topic in DEFAULT_TOPICS:
        line = re.search(rf'^  {re.escape(topic)}: (\d+) \(peak lag ([\d.]+) ms, '
                         r'in the queue ([\d.]+) ms\)$', log, re.MULTILINE)
        assert line, log
        recorded, lag, queue = int(line[1]), float(line[2]), float(line[3])
        assert recorded == counts[topic] == 8000, log
        # the messages published while it was stopped waited for it, the first ~1.5 s;
        # arrival comes after publish, so the wait in the reader is part of the lag
        assert lag >= 1000.0 and 0.0 <= queue <= lag, log


def test_with_the_nodes_transports_a_stall_trips_the_shared_memory_health_check(
        spawn, ros_env, tmp_path):
    """
    The case the setting removes: the recorder on shared memory, stopped 5 s.

    Fast DDS's watchdog finds the port the stopped recorder listens on "not ok" and the
    next process to open it replaces it (docs/bags.md, "Transport"): the precondition of
    the CI loss, seen in every 5 s stall measured (docs/benchmarks/recorder_stall_5s.json).
    It also shows that the segment and port checks of the test above can fail.  Not
    asserted: a loss.  Fast DDS recovered in every such run of the records with its default
    health check (docs/benchmarks/recorder_stall*.json), so no test here shows the loss
    itself; when one happens all the same (the publisher's samples then stay
    unacknowledged), the bag's completeness lines must name exactly what is missing.
    """
    bag = tmp_path / 'shm'
    report, code, log, segments, replaced = stalled_recording(
        spawn, ros_env, bag, ros_env, stall=5.0)
    assert code == 0, log
    assert any('fastrtps_port' in s for s in segments), segments
    assert replaced, 'no port the recorder listened on was replaced'
    # Fast DDS usually recovers; when it does not (rare here), every loss is named.
    # Oracle: the messages per topic as rosbags' reader counts them, not bag_counts'.
    with Reader(bag) as reader:
        held = dict.fromkeys(report['published'], 0)
        for connection in reader.connections:
            if connection.topic in held:
                held[connection.topic] += connection.msgcount
    stamps = {}
    lines = incomplete_lines(bag_counts(report['published'], topic_tally(bag, stamps_of=stamps)),
                             stamps=stamps)
    short = [(topic, want, held[topic]) for topic, want in report['published'].items()
             if held[topic] < want]
    assert len(lines) == len(short), (lines, held)
    for line, (topic, want, got) in zip(lines, short):
        assert line.startswith(f'{topic}: {got} of {want} recorded ({want - got} missing)'), line


def test_stop_writes_what_was_queued_before_closing(spawn, ros_env, tmp_path):
    """Stopped right after a 4 kHz burst (faster than it writes), nothing is lost."""
    bag = tmp_path / 'burst'
    recorder = start_recorder(spawn, ros_env, bag)
    report = publish_load(ros_env, 2.0, rate=4000.0)
    code, log = stop(spawn, recorder)
    assert code == 0, log
    run = read_run(bag)
    assert {t: run.counts[t] for t in DEFAULT_TOPICS} == report['published']


def test_sigterm_closes_the_bag_and_reports_counts(spawn, ros_env, tmp_path):
    bag = tmp_path / 'term'
    recorder = start_recorder(spawn, ros_env, bag, storage='sqlite3')
    report = publish_load(ros_env, 1.0, rate=200.0)
    time.sleep(0.3)
    code, log = stop(spawn, recorder, signal.SIGTERM)
    assert code == 0, log
    assert 'closed' in log and f'{sum(report["published"].values())} messages' in log
    assert not (bag / 'term.db3-journal').exists()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'sqlite3' and info['version'] == 9
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    # (the default /diagnostics too: subscribed, silent here, listed with no messages)
    assert counts == {**report['published'], '/diagnostics': 0}
    assert not read_run(bag).recovered   # closed: the db's metadata table is filled


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkilled_recorder_leaves_a_bag_readable_up_to_shortly_before(
        spawn, ros_env, tmp_path, storage):
    bag = tmp_path / 'killed'
    recorder = start_recorder(spawn, ros_env, bag, storage=storage)
    publisher = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.benchmarks.bag_bench', 'publish',
                       '--duration', '6'], env=ros_env)
    deadline = time.monotonic() + 30
    while True:  # wait for the first flush of published messages, then record 1.5 s more
        text = (bag / 'metadata.yaml').read_text() if (bag / 'metadata.yaml').exists() else ''
        if 'message_count: 0\n' not in text and 'message_count:' in text:
            break
        assert time.monotonic() < deadline, spawn.read_log(publisher)
        time.sleep(0.05)
    time.sleep(1.5)
    killed_at = time.time_ns()
    spawn.stop(recorder, signal.SIGKILL)
    recorder.wait(timeout=10)
    assert publisher.poll() is None, 'the publisher must still be publishing at the kill'
    with open_bag(bag) as (readers, _, _, _):
        last = max(stamp for reader in readers for _, stamp, _ in reader.messages())
    lost = (killed_at - last) / 1e9
    assert 0 <= lost < FLUSH_PERIOD + 0.25, f'{lost:.3f} s before the kill is missing'
    run = read_run(bag)
    assert run.recovered  # it says the bag was not closed
    # every state from the first recorded to the last, 1 ms apart (the load publisher's
    # stamps), over at least the 1.5 s recorded after the first flush less what is lost
    stamps = sorted(run.states)
    span = (stamps[-1] - stamps[0]) / 1e9
    assert span >= 1.5 - (FLUSH_PERIOD + 0.25), span
    assert len(stamps) == run.counts['/joint_states'] == round(span * 1000) + 1, \
        (len(stamps), run.counts['/joint_states'], span)
    series, unmatched = run.series()
    assert len(series) >= run.counts['/joint_states'] - 1 and unmatched <= 1


TALKER = textwrap.dedent("""
    import sys
    import time

    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    count = int(sys.argv[1])
    rclpy.init()
    # Stands in for the controller node: the recorder asks it for these parameters.
    node = rclpy.create_node('cnf_controller', parameter_overrides=[
        Parameter('control.controller', value='af'), Parameter('joints', value=['a', 'b'])],
        automatically_declare_parameters_from_overrides=True)
    publisher = node.create_publisher(
        String, '/chatter', QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + 30
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    for k in range(count):
        publisher.publish(String(data=str(k)))
        rclpy.spin_once(node, timeout_sec=0.01)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:  # answer the recorder's parameter request
        rclpy.spin_once(node, timeout_sec=0.05)
    print('published', count, flush=True)
""")


def test_discovered_best_effort_topic_and_controller_name(spawn, ros_env, tmp_path):
    """A topic outside the contract is typed by discovery; QoS and provenance recorded."""
    bag = tmp_path / 'chatter'
    recorder = start_recorder(spawn, ros_env, bag, topics=['/chatter'])
    talker = subprocess.run([sys.executable, '-c', TALKER, '200'], env=ros_env,
                            capture_output=True, text=True, timeout=90)
    assert talker.returncode == 0, talker.stderr
    code, log = stop(spawn, recorder)
    assert code == 0, log
    with Reader(bag) as reader:
        (connection,) = reader.connections
        assert connection.msgtype == 'std_msgs/msg/String' and connection.msgcount == 200
        (offered,) = connection.ext.offered_qos_profiles
        assert offered.reliability == QosReliability.BEST_EFFORT
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data'] == {'controller': 'af', 'joints': 'a,b'}


def test_bad_parameters_exit_non_zero_with_a_message(spawn, ros_env, tmp_path):
    proc = spawn(recorder_command(tmp_path / 'x') + ['-p', 'storage:=zip'], env=ros_env)
    assert proc.wait(timeout=30) == 2
    assert "parameter 'storage' = 'zip': must be one of mcap, sqlite3" in spawn.read_log(proc)
    os.makedirs(tmp_path / 'taken')
    proc = spawn(recorder_command(tmp_path / 'taken'), env=ros_env)
    assert proc.wait(timeout=30) == 2
    log = spawn.read_log(proc)
    assert 'cannot create bag' in log and 'exists' in log and 'Traceback' not in log
