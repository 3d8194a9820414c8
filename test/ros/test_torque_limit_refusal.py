"""
A parameter client cannot raise cnf_controller's torque clamp; it can lower it (issue 21, item 3).

The controller (built in this process, on this run's own ROS domain) drives the paper arm
from its URDF (config/robots/paper_arm.urdf, <limit effort> 100 and 50 N*m) with a
configured control.torque_limit below the URDF's and gains that saturate both joints, so
every command sits on the clamp.  A set_parameters request that would lift it above the
URDF's limit, or above its current value, is refused with the rule; the commands stay at
the old limit.  A lower limit is accepted and clamps the very next command.  The states
answered after each response are told apart by their stamps (the internals carry the
state stamp and the command of each step).
"""

import contextlib
import os
import time

from cnf_fuzzy_ros.wire.topic_contract import internals_index
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAPER_ARM = os.path.join(REPO_ROOT, 'config', 'robots', 'paper_arm.urdf')
JOINTS = ['joint1', 'joint2']
URDF_EFFORT = [100.0, 50.0]      # paper_arm.urdf's <limit effort>, read from the file by hand
START_LIMIT = [30.0, 20.0]       # configured at start, below the URDF's
LOWER_LIMIT = [12.0, 5.0]
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
INDEX = internals_index(len(JOINTS))
TAU = [INDEX[f'tau{i + 1}'] for i in range(len(JOINTS))]


class Probe:
    """The test's side of the controller's topics: states, references, commands, internals."""

    def __init__(self, node, executor, ns):
        self.node, self.executor = node, executor
        self.commands, self.steps = [], []     # steps: (state stamp [ns], command)
        node.create_subscription(Float64MultiArray, f'{ns}/effort_controller/commands',
                                 lambda m: self.commands.append(tuple(m.data)), QOS)
        node.create_subscription(Float64MultiArray, f'{ns}/cnf_controller/internals',
                                 self.on_internals, QOS)
        self.states = node.create_publisher(JointState, f'{ns}/joint_states', QOS)
        self.references = node.create_publisher(JointTrajectory, f'{ns}/joint_reference', QOS)
        self.stamp_ns = time.time_ns()

    def on_internals(self, msg):
        row = msg.data
        stamp = int(row[INDEX['state_stamp_sec']]) * 1_000_000_000 \
            + int(row[INDEX['state_stamp_nanosec']])
        self.steps.append((stamp, tuple(row[i] for i in TAU)))

    def spin_until(self, condition, timeout):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            self.executor.spin_once(timeout_sec=0.005)

    def send(self):
        """One reference point (q_d = 0) and one joint state q = (0.3, 0.2), 2 ms on."""
        self.stamp_ns += 2_000_000
        stamp = divmod(self.stamp_ns, 1_000_000_000)
        ref = JointTrajectory(joint_names=JOINTS,
                              points=[JointTrajectoryPoint(positions=[0.0, 0.0])])
        ref.header.stamp.sec, ref.header.stamp.nanosec = stamp
        self.references.publish(ref)
        msg = JointState(name=JOINTS, position=[0.3, 0.2], velocity=[0.0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        self.states.publish(msg)
        end = time.monotonic() + 0.002
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.0005)

    def feed_until(self, condition, timeout=10.0):
        """Keep sending (the watchdog stays quiet) until ``condition()``."""
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, 'timed out'
            self.send()

    def steps_after(self, stamp_ns):
        return [command for stamp, command in self.steps if stamp > stamp_ns]


@contextlib.contextmanager
def controller_here(ns, parameters):
    """Yield (Probe, AsyncParameterClient) of a ControllerNode built in this process."""
    from cnf_fuzzy_ros.ros.controller_node import ControllerNode
    for node, executor in in_process_node(f'probe_{ns.strip("/")}'):
        controller = ControllerNode(
            context=node.context, namespace=ns,
            parameter_overrides=[Parameter(k, value=v) for k, v in parameters.items()])
        executor.add_node(controller)
        activate_controller(node, executor, ns)   # as a spawner: configure, activate
        probe = Probe(node, executor, ns)
        client = AsyncParameterClient(node, f'{ns}/cnf_controller')
        try:
            yield probe, client
        finally:
            executor.remove_node(controller)
            controller.destroy_node()


def assert_on_the_clamp(commands, limit):
    """Every command within +-limit, and (the law saturates) every one on it."""
    assert commands, 'no step'
    for command in commands:
        assert [abs(c) for c in command] == limit, (command, limit)


def test_a_parameter_client_cannot_raise_the_torque_limit_and_can_lower_it():
    parameters = {'model.source': 'urdf', 'model.urdf': PAPER_ARM,
                  'simulation.mode': 'realtime',
                  'simulation.realtime_diagnostics_decimation': 1,   # every step's internals
                  'control.torque_limit': START_LIMIT,
                  # kp = 900 /s^2 on e = (0.3, 0.2) rad: far beyond either clamp
                  'control.alpha': 30.0, 'control.accel_limit': 1000.0,
                  # on a loaded machine a late state must not engage the watchdog, whose
                  # resume ramp would take the commands off the clamp (not the subject)
                  'watchdog.timeout': 5.0, 'watchdog.resume_ramp_time': 0.0}
    with controller_here('/torque_refusal', parameters) as (probe, client):
        assert client.wait_for_services(timeout_sec=10)
        probe.spin_until(lambda: probe.states.get_subscription_count()
                         and probe.references.get_subscription_count(), 30)
        probe.feed_until(lambda: len(probe.steps) > 50)
        assert_on_the_clamp([c for _, c in probe.steps[-20:]], START_LIMIT)

        def set_limit(limit):
            """Send the request while the states keep coming; return (result, last stamp)."""
            future = client.set_parameters([Parameter('control.torque_limit', value=limit)])
            probe.feed_until(future.done)
            return future.result().results[0], probe.stamp_ns

        # the start-time allowance is read-only: a client cannot lift the cap either
        future = client.set_parameters(
            [Parameter('control.allow_torque_limit_above_urdf', value=True)])
        probe.feed_until(future.done)
        assert not future.result().results[0].successful
        # above the URDF's effort: the model refuses it, naming both numbers
        result, answered = set_limit([120.0, 20.0])
        assert not result.successful
        assert ("joint 'joint1' limit 120 N*m is above the URDF's <limit effort> 100 N*m"
                in result.reason), result.reason
        # below the URDF's but above the current value: the only-down rule refuses it
        result, raised = set_limit([40.0, 20.0])
        assert not result.successful
        assert "'joint1' 30 -> 40 N*m" in result.reason, result.reason
        assert 'may only be lowered or stay the same' in result.reason
        probe.feed_until(lambda: len(probe.steps_after(raised)) > 30)
        assert_on_the_clamp(probe.steps_after(answered), START_LIMIT)
        # lowering: taken at once, the first state answered after the response is clamped
        result, lowered = set_limit(LOWER_LIMIT)
        assert result.successful, result.reason
        probe.feed_until(lambda: len(probe.steps_after(lowered)) > 30)
        assert_on_the_clamp(probe.steps_after(lowered), LOWER_LIMIT)
        # the published commands never left the start limit, nor the URDF's
        probe.spin_until(lambda: len(probe.commands) >= len(probe.steps), 5)
        assert all(abs(c) <= limit for command in probe.commands
                   for c, limit in zip(command, START_LIMIT))
        assert probe.commands[-1] == probe.steps[-1][1]
        assert [abs(c) for c in probe.commands[-1]] == LOWER_LIMIT
        assert all(s <= u for s, u in zip(START_LIMIT, URDF_EFFORT))
