"""
cnf_controller's lifecycle over DDS, driven as ros2_control's spawner drives a controller.

A controller process (autostart false, the default) and this test's node on the run's
own domain: nothing is commanded before activate; after activate every command is the
blend (1 - s) safe + s law, s rising linearly over watchdog.resume_ramp_time, checked
state by state against the law of a second TrackingController run here on the inputs
this test sent (not the node's blend code); deactivate gives one zero effort,
acknowledged, then silence; transitions from a wrong state are refused; cleanup saves
theta.  Then inf and NaN injected into the law and the safe output of a ControllerNode
built in this process: every state still gets a finite command, and the counts say so.
"""

import json
import math
import sys
import time

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.ros.lifecycle_client import LifecycleClient
from cnf_fuzzy_ros.safety.reference_buffer import step_dt
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, wait_for_log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
RAMP = 0.1          # [s] watchdog.resume_ramp_time
PERIOD_NS = 2_000_000
JOINTS = ['joint1', 'joint2']
STAMP, TAU = INTERNALS_INDEX['state_stamp_sec'], INTERNALS_INDEX['tau1']


@pytest.fixture
def ros():
    yield from in_process_node('test_lifecycle')


def q_at(k):
    return (0.3 + 0.002 * (k % 50), 0.2 - 0.001 * (k % 30))


class Driver:
    """This test's side: states and references out, commands and internals in."""

    def __init__(self, node, executor, ns):
        self.node, self.executor = node, executor
        self.commands, self.internals = [], []
        node.create_subscription(Float64MultiArray, f'{ns}/effort_controller/commands',
                                 lambda m: self.commands.append(tuple(m.data)), QOS)
        node.create_subscription(Float64MultiArray, f'{ns}/cnf_controller/internals',
                                 lambda m: self.internals.append(list(m.data)), QOS)
        self.states = node.create_publisher(JointState, f'{ns}/joint_states', QOS)
        self.references = node.create_publisher(JointTrajectory, f'{ns}/joint_reference', QOS)
        self.start, self.k, self.sent = time.time_ns(), 0, {}

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.001)

    def spin_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            self.executor.spin_once(timeout_sec=0.005)

    def feed(self, steps):
        for _ in range(steps):
            stamp_ns = self.start + self.k * PERIOD_NS
            stamp = divmod(stamp_ns, 1_000_000_000)
            ref = JointTrajectory(joint_names=JOINTS,
                                  points=[JointTrajectoryPoint(positions=[0.0, 0.0],
                                                               velocities=[0.0, 0.0],
                                                               accelerations=[0.0, 0.0])])
            ref.header.stamp.sec, ref.header.stamp.nanosec = stamp
            self.references.publish(ref)
            q = q_at(self.k)
            msg = JointState(name=JOINTS, position=list(q), velocity=[0.05, -0.05])
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
            self.states.publish(msg)
            self.sent[stamp_ns] = q
            self.k += 1
            self.spin(PERIOD_NS * 1e-9)


def stamp_of(row):
    return int(row[STAMP]) * 1_000_000_000 + int(row[STAMP + 1])


def law_oracle(driver, rows):
    """Return (stamp, expected command) per internals row: the blend of an independent law."""
    oracle = TrackingController('cnf_af2')
    first = stamp_of(rows[0])
    last, out = None, []
    for row in rows:
        stamp = stamp_of(row)
        s = min(1.0, (stamp - first) * 1e-9 / RAMP)
        dt = 0.0 if s < 1.0 else step_dt(stamp, last, 0.001)
        law = oracle.step(driver.sent[stamp], (0.05, -0.05), (0.0, 0.0), (0.0, 0.0),
                          (0.0, 0.0), dt)
        last = stamp
        out.append((s, [s * t for t in law]))   # safe output zero: (1 - s) 0 + s law
    return out


def test_lifecycle_as_a_spawner_drives_it(ros, ros_env, spawn, tmp_path):
    node, executor = ros
    ns = '/life'
    theta_file = tmp_path / 'theta.json'
    proc = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node', '--ros-args',
                  '-r', f'__ns:={ns}', '-p', 'simulation.mode:=realtime',
                  '-p', 'simulation.realtime_diagnostics_decimation:=1',
                  '-p', f'watchdog.resume_ramp_time:={RAMP}',
                  # a late state on a loaded machine must not engage the watchdog here
                  '-p', 'watchdog.timeout:=5.0',
                  '-p', f'adaptive.theta_file:={theta_file}'], ros_env)
    driver = Driver(node, executor, ns)
    client = LifecycleClient(node, f'{ns}/cnf_controller')
    assert client.wait_ready(executor, 60)
    assert client.get_label(executor) == 'unconfigured'
    # a transition from a wrong state is refused
    assert client.transition(executor, 'activate') == (False, 'unconfigured')
    assert client.transition(executor, 'configure', 120) == (True, 'inactive')
    assert client.transition(executor, 'deactivate') == (False, 'inactive')
    driver.spin_until(lambda: driver.states.get_subscription_count()
                      and driver.references.get_subscription_count(), 30)
    # inactive: states and references flow, nothing is commanded
    driver.feed(100)
    driver.spin(0.5)
    assert driver.commands == [] and driver.internals == []
    assert client.transition(executor, 'activate') == (True, 'active')
    wait_for_log(spawn, proc, 'activated: commanding from the next joint state')
    driver.feed(150)   # 0.3 s of states, the ramp is 0.1 s
    # every state answered: the last one fed while inactive (at activate) and these
    driver.spin_until(lambda: len(driver.internals) >= 151 and len(driver.commands) >= 151, 20)
    driver.spin(0.2)
    rows = driver.internals
    assert driver.sent[stamp_of(rows[0])] == q_at(99)   # the state pending at activate
    expected = law_oracle(driver, rows)
    fractions = [s for s, _ in expected]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert any(0.2 < s < 0.8 for s in fractions)   # the ramp was seen in between
    for row, (s, command) in zip(rows, expected):
        assert np.allclose(row[TAU:TAU + 2], command, rtol=1e-9, atol=1e-9), \
            (s, row[TAU:], command)
    assert len(driver.commands) == len(rows) == 151   # one command per state answered
    assert [list(c) for c in driver.commands] == [row[TAU:TAU + 2] for row in rows]
    # deactivate: one zero, acknowledged, then silence while the states go on
    before = len(driver.commands)
    assert client.transition(executor, 'deactivate') == (True, 'inactive')
    driver.spin_until(lambda: len(driver.commands) > before, 5)
    wait_for_log(spawn, proc, 'sent once, acknowledged')
    driver.feed(100)
    driver.spin(0.5)
    assert driver.commands[before:] == [(0.0, 0.0)]
    # cleanup saves theta
    assert client.transition(executor, 'cleanup') == (True, 'unconfigured')
    wait_for_log(spawn, proc, f'cleaned up; theta saved to {theta_file}')
    saved = json.loads(theta_file.read_text())
    assert np.isfinite(np.array(saved['theta'])).all()
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
    assert 'Traceback' not in spawn.read_log(proc)


@pytest.mark.parametrize('bad', [math.inf, math.nan])
def test_injected_non_finite_torques_and_safe_outputs_give_finite_counted_commands(bad, ros):
    from cnf_fuzzy_ros.ros.controller_node import ControllerNode
    node, executor = ros
    ns = '/nonfinite'
    controller = ControllerNode(
        context=node.context, namespace=ns, parameter_overrides=[
            Parameter('simulation.mode', value='realtime'),
            Parameter('watchdog.safe_output', value='gravity'),
            Parameter('watchdog.resume_ramp_time', value=0.0),
            Parameter('watchdog.timeout', value=5.0)])
    executor.add_node(controller)
    try:
        driver = Driver(node, executor, ns)
        activate_controller(node, executor, ns)
        driver.spin_until(lambda: driver.states.get_subscription_count()
                          and driver.references.get_subscription_count(), 30)
        driver.feed(20)
        driver.spin_until(lambda: len(driver.commands) >= 20, 10)
        core = controller.session.core
        core.controller.step = lambda *args: (bad, 1.0)     # the law's torque
        driver.feed(20)
        driver.spin_until(lambda: len(driver.commands) >= 40, 10)
        gravity = core.controller.model.gravity
        core.controller.model.gravity = lambda q: (bad, 0.0)   # and the safe output
        driver.feed(20)
        driver.spin_until(lambda: len(driver.commands) >= 60, 10)
        commands = driver.commands
        assert len(commands) == 60 and all(map(math.isfinite, np.ravel(commands)))
        hold = [TrackingController('cnf_af2').gravity_hold(q_at(k)) for k in range(20, 40)]
        assert np.allclose(commands[20:40], hold)
        assert commands[40:] == [(0.0, 0.0)] * 20
        assert core.counters['non_finite_torque'] == 40
        assert core.counters['non_finite_safe_output'] == 20
        core.controller.model.gravity = gravity
    finally:
        executor.remove_node(controller)
        controller.destroy_node()


def test_autostart_configures_and_activates_and_a_refused_configure_ends_the_start(
        ros, ros_env, spawn, tmp_path):
    node, executor = ros
    bad = tmp_path / 'bad.json'
    bad.write_text('{')
    started = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node', '--ros-args',
                     '-r', '__ns:=/auto', '-p', 'autostart:=true'], ros_env)
    refused = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node', '--ros-args',
                     '-r', '__ns:=/auto_bad', '-p', 'autostart:=true',
                     '-p', f'adaptive.theta_file:={bad}'], ros_env)
    client = LifecycleClient(node, '/auto/cnf_controller')
    assert client.wait_ready(executor, 60)
    wait_for_log(spawn, started, 'activated: commanding from the next joint state', 120)
    assert client.get_label(executor) == 'active'
    # nobody would be there to ask again: the start is refused with the reason, exit 2
    assert refused.wait(timeout=120) == 2
    log = spawn.read_log(refused)
    assert "refusing to start: parameter 'adaptive.theta_file'" in log, log
    assert 'Traceback' not in log
    spawn.stop(started)
    assert started.wait(timeout=20) == 0
