"""
A real watchdog engagement over DDS, recorded by bag_recorder, in cnf_fuzzy_analyze's report.

This process drives a realtime cnf_controller (own domain) with joint states and
one-point references stamped on the wall clock; for PAUSE_S it sends the states only,
so the reference points end and the watchdog engages, then the references come again
and it releases.  bag_recorder records its default topics (with /diagnostics).  The bag's
report must show that engagement where the test made it, and as many engagements as
the ERROR switches this process itself received on /diagnostics.
"""

import json
import sys
import time

from cnf_fuzzy_ros.apps import analyze
from cnf_fuzzy_ros.bags.writer import recorder_command
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import in_process_node, spin_until, wait_for_log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
MS = 1_000_000
TIMEOUT = 0.2          # [s] watchdog.timeout: a loaded machine's hiccup stays below it
PAUSE_S = 1.0          # [s] of states without references
PERIOD_S = 0.002       # [s] between two states


@pytest.fixture
def ros():
    yield from in_process_node('test_watchdog_bag')


def test_a_stale_reference_engagement_is_in_the_bag_report(ros, ros_env, spawn, tmp_path):
    node, executor = ros
    levels = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: levels.extend(
        int.from_bytes(s.level, 'little') if isinstance(s.level, bytes) else int(s.level)
        for s in m.status if s.name.endswith('input watchdog')), QOS)
    internals = []
    node.create_subscription(Float64MultiArray, '/cnf_controller/internals',
                             internals.append, QOS)
    states = node.create_publisher(JointState, '/joint_states', QOS)
    references = node.create_publisher(JointTrajectory, '/joint_reference', QOS)
    bag = tmp_path / 'bag_cnf_af2'
    recorder = spawn(recorder_command(bag, controller='cnf_af2'), env=ros_env)
    wait_for_log(spawn, recorder, 'recording')
    controller = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node',
                        '--ros-args', '-p', 'simulation.mode:=realtime',
                        '-p', 'control.controller:=cnf_af2', '-p', 'autostart:=true',
                        '-p', 'simulation.realtime_diagnostics_decimation:=1',
                        '-p', f'watchdog.timeout:={TIMEOUT}'], env=ros_env)
    spin_until(executor, lambda: states.get_subscription_count() >= 2
               and references.get_subscription_count() >= 2, 120,
               lambda: spawn.read_log(controller))
    sent = {'last': 0}

    def send(seconds, with_reference):
        """Publish a state (and its reference point) every PERIOD_S for ``seconds``."""
        stamps = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stamp = max(sent['last'] + MS, time.time_ns() // MS * MS)
            sent['last'] = stamp
            sec, nanosec = divmod(stamp, 1_000_000_000)
            if with_reference:
                msg = JointTrajectory(joint_names=['joint1', 'joint2'], points=[
                    JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0],
                                         accelerations=[0.0, 0.0])])
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
                references.publish(msg)
            state = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                               velocity=[0.0, 0.0])
            state.header.stamp.sec, state.header.stamp.nanosec = sec, nanosec
            states.publish(state)
            stamps.append(stamp)
            pause = time.monotonic() + PERIOD_S
            while time.monotonic() < pause:
                executor.spin_once(timeout_sec=0.0005)
        return stamps

    deadline = time.monotonic() + 60
    while len(internals) < 100:   # until the controller steps (its command matched)
        assert time.monotonic() < deadline, spawn.read_log(controller)
        send(0.2, True)
    before = send(1.0, True)
    paused = send(PAUSE_S, False)
    after = send(1.5, True)
    end = time.monotonic() + 1.0      # the states stop: the watchdog engages once more
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    spawn.stop(controller)
    assert controller.wait(timeout=30) == 0, spawn.read_log(controller)
    spawn.stop(recorder)
    assert recorder.wait(timeout=30) == 0, spawn.read_log(recorder)

    out = tmp_path / 'out'
    assert analyze.main([str(bag), '--out', str(out), '--quiet']) == 0
    (entry,) = json.loads((out / 'metrics.json').read_text())['runs']
    watchdog = entry['watchdog']
    # as many engagements as ERROR switches seen live (the one of the pause, and one for
    # each stall of this process longer than TIMEOUT, should a loaded machine make one)
    rising = sum(1 for a, b in zip(levels, levels[1:]) if b == 2 and a != 2)
    assert watchdog['recorded'] and watchdog['engagements'] + \
        watchdog['after_last_state'] == rising >= 1, (watchdog, levels)
    # the pause's: from the first state more than TIMEOUT past the last reference
    # point, to the first state after the references came again (a few periods later
    # on a loaded machine)
    last_point = before[-1] * 1e-9
    first_stale = next(s for s in paused if s * 1e-9 - last_point > TIMEOUT) * 1e-9
    engaged = [s for s in watchdog['spans'] if s['mode'] == 'engaged']
    span = min(engaged, key=lambda s: abs(s['start'] - first_stale))
    assert span['start'] == pytest.approx(first_stale, abs=0.05), (span, first_stale)
    # 1 us below: the bag's stamp in float seconds is rounded another way than ns * 1e-9
    # (at 1.8e9 s a float's step is 2.4e-7 s)
    assert after[0] * 1e-9 - 1e-6 <= span['end'] <= after[0] * 1e-9 + 0.1, \
        (span, after[0] * 1e-9)
    report = (out / 'report.md').read_text()
    assert f"{span['start']:.3f}-{span['end']:.3f}" in report
    assert f"| cnf_af2 | {watchdog['engagements']} | {watchdog['engaged_s']:.3f} |" in report
