"""
trajectory_generator's windows and cnf_controller following them, over DDS (own domain).

The generator on wall time (its realtime use) publishes overlapping 101-point windows;
a realtime controller fed joint states stamped off the grid steps with the quintic
between the window's points (its internals' q_d against the analytic sine); when the
generator stops, the points run out and the watchdog engages.
"""

import math
import sys
import time

from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.params.schema import SPECS
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX, stamp_ns
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, spin_until, wait_for_log
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
NS = '/ref_windows'
MS = 1_000_000


def node_argv(module, *ros_args):
    return [sys.executable, '-m', f'cnf_fuzzy_ros.ros.{module}', '--ros-args',
            '-r', f'__ns:={NS}', *ros_args]


@pytest.fixture
def ros():
    yield from in_process_node('test_reference_windows')


def test_windows_are_followed_between_points_and_a_stopped_generator_engages_the_watchdog(
        ros, ros_env, spawn):
    node, executor = ros
    windows, internals, watchdog = [], [], []
    node.create_subscription(JointTrajectory, f'{NS}/joint_reference', windows.append, QOS)
    node.create_subscription(Float64MultiArray, f'{NS}/cnf_controller/internals',
                             lambda m: internals.append(list(m.data)), QOS)
    node.create_subscription(
        DiagnosticArray, '/diagnostics', lambda m: watchdog.extend(
            (s.level, s.message) for s in m.status if s.name.endswith('input watchdog')), QOS)
    commands = []   # the controller steps once its command reaches a subscriber
    node.create_subscription(Float64MultiArray, f'{NS}/effort_controller/commands',
                             commands.append, QOS)
    states = node.create_publisher(JointState, f'{NS}/joint_states', QOS)
    controller = spawn(node_argv('controller_node', '-p', 'simulation.mode:=realtime',
                                 '-p', 'simulation.realtime_diagnostics_decimation:=1'),
                       ros_env)
    activate_controller(node, executor, NS)   # as a spawner: configure, activate
    generator = spawn(node_argv('trajectory_node'), ros_env)
    wait_for_log(spawn, generator, 'windows of 101 points at 20 Hz')
    spin_until(executor, lambda: len(windows) >= 8 and states.get_subscription_count(), 30,
               lambda: spawn.read_log(controller))
    # the windows: 101 grid points 1 ms apart from their stamp, the reference's samples,
    # each overlapping the next
    reference = Reference()
    for msg in windows[:3]:
        start = stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert start % MS == 0 and len(msg.points) == 101
        for i, point in enumerate(msg.points):
            offset = stamp_ns(point.time_from_start.sec, point.time_from_start.nanosec)
            assert offset == i * MS
            expected = reference.sample((start + offset) // MS * 1e-3)
            assert (tuple(point.positions), tuple(point.velocities),
                    tuple(point.accelerations)) == expected
    # in order, and each overlapping the next while the generator keeps its rate: the
    # realtime generator stamps a window with the grid point at or before its (wall) tick,
    # so a tick the loaded machine delays by more than a period leaves a gap (the schema's
    # window_duration >= 2 / window_rate is what covers one late tick): most pairs overlap
    span = round(1e9 * SPECS['reference.window_duration'].default)
    starts = [stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec) for m in windows]
    steps = [b - a for a, b in zip(starts, starts[1:])]
    assert all(step >= 0 for step in steps), steps
    assert sum(step < span for step in steps) > len(steps) / 2, steps
    # states stamped on the generator's (wall) clock, off the 1 ms grid
    stamps = []
    deadline = time.monotonic() + 20
    while len(internals) < 100:
        assert time.monotonic() < deadline, spawn.read_log(controller)
        stamp = time.time_ns() // MS * MS + 370_000
        msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        states.publish(msg)
        stamps.append(stamp)
        end = time.monotonic() + 0.002
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.0005)
    # the controller's q_d at each answered stamp: the sine within 1e-6 rad
    q_ref = INTERNALS_INDEX['q_ref1']
    for row in internals[-50:]:
        t = stamp_ns(row[0], row[1]) * 1e-9
        assert stamp_ns(row[0], row[1]) % MS == 370_000
        assert abs(row[q_ref] - math.sin(t)) <= 1e-6, (t, row[q_ref])
    # the generator stops: the states go on, the points run out, the watchdog engages
    spawn.stop(generator)
    assert generator.wait(timeout=20) == 0
    # (a busy machine may also stall this test's states for more than the timeout, an
    # engagement for another reason: /diagnostics names the current one, 1 Hz)
    watchdog.clear()
    deadline = time.monotonic() + 10
    while not any(level == b'\x02' and 'reference points end' in message
                  for level, message in watchdog):
        assert time.monotonic() < deadline, (watchdog, spawn.read_log(controller))
        for _ in range(50):
            stamp = time.time_ns()
            msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                             velocity=[0.0, 0.0])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            states.publish(msg)
            end = time.monotonic() + 0.002
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.0005)
    assert 'watchdog engaged' in spawn.read_log(controller)


def test_on_sim_time_a_window_goes_out_every_50_ms_of_clock_and_again_when_it_goes_back(
        ros, ros_env, spawn):
    """
    Windows follow /clock: at the first clock step, then every 1 / window_rate of it.

    A clock that goes back (a restarted plant) gets a window at once.  Oracle: the
    stamps of the windows, from the clock steps sent here.
    """
    node, executor = ros
    ns = f'{NS}_clock'
    proc = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.trajectory_node', '--ros-args',
                  '-p', 'use_sim_time:=true', '-r', f'__ns:={ns}',
                  '-r', f'/clock:={ns}/clock'], ros_env)
    windows = []
    sub = node.create_subscription(
        JointTrajectory, f'{ns}/joint_reference',
        lambda m: windows.append((stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec) // MS,
                                  len(m.points))), QOS)
    clock_pub = node.create_publisher(ClockMsg, f'{ns}/clock', QOS)
    wait_for_log(spawn, proc, 'reference for')
    spin_until(executor, lambda: sub.get_publisher_count() > 0
               and clock_pub.get_subscription_count() > 0 and windows, 30)
    windows.clear()   # the resend to this new subscriber

    def clock(ms):
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(ms * MS, 1_000_000_000)
        clock_pub.publish(msg)
    for ms in [*range(1, 121), 30, 31]:     # 120 -> 30: the clock went back
        clock(ms)
        executor.spin_once(timeout_sec=0.001)
    spin_until(executor, lambda: len(windows) >= 4, 20, lambda: windows)
    executor.spin_once(timeout_sec=0.5)   # nothing more comes
    assert windows == [(1, 101), (51, 101), (101, 101), (30, 101)], windows
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
