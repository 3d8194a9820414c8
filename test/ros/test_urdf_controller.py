"""
cnf_controller on an arm from its URDF (config/robots/ur5e.urdf), the ros2_control way.

The URDF from the robot_description parameter and from the robot_description topic
(transient local, as robot_state_publisher publishes it), as real processes; a refused
configure, nothing published and a diagnostics ERROR naming the problem for every bad
URDF input, a URDF that changes
while the controller runs (taken only with the same joints), joint-state names that do
not match the model, and the /joint_states reliability parameter, with the node built in
this process (no start-up cost; a callback that raised would fail the test).
"""

import contextlib
import os
import sys
import time

from cnf_fuzzy_ros.ros.lifecycle_client import LifecycleClient
from cnf_fuzzy_ros.wire.topic_contract import internals_fields, internals_index, internals_label
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, wait_for_log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UR5E = os.path.join(REPO_ROOT, 'config', 'robots', 'ur5e.urdf')
PAPER_ARM = os.path.join(REPO_ROOT, 'config', 'robots', 'paper_arm.urdf')
#: The UR5e's actuated joints in URDF order, and its <limit effort> (read from the file
#: by hand: the controller's order and limits must be these).
UR5E_JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
               'wrist_2_joint', 'wrist_3_joint']
UR5E_EFFORT = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
#: What a joint_state_broadcaster of a UR5e with a gripper might send: its own order, an
#: extra joint, NaN where an interface is missing.
BROADCAST = ['wrist_3_joint', 'gripper_joint', 'elbow_joint', 'shoulder_pan_joint',
             'wrist_1_joint', 'shoulder_lift_joint', 'wrist_2_joint']
Q = {name: 0.1 * (i + 1) for i, name in enumerate(UR5E_JOINTS)}
QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ERROR, WARN, OK = b'\x02', b'\x01', b'\x00'
NO_ACTUATED_JOINT = ('<robot name="frame"><link name="base"/><link name="tool"/>'
                     '<joint name="mount" type="fixed"><parent link="base"/>'
                     '<child link="tool"/></joint></robot>')


def read(path):
    with open(path, encoding='utf-8') as stream:
        return stream.read()


def heavier_ur5e():
    """Return the UR5e with a heavier upper arm: other dynamics, the same joints."""
    text = read(UR5E)
    assert text.count('<mass value="8.058"/>') == 1
    return text.replace('<mass value="8.058"/>', '<mass value="9.5"/>')


class Probe:
    """This test's side of the controller's topics in namespace ``ns``."""

    def __init__(self, node, executor, ns, state_reliability=ReliabilityPolicy.RELIABLE):
        self.node, self.executor, self.ns = node, executor, ns
        self.commands, self.internals, self.models, self.watchdogs = [], [], [], []
        self.labels = []
        self.entities = [
            node.create_subscription(Float64MultiArray, f'{ns}/effort_controller/commands',
                                     lambda m: self.commands.append(tuple(m.data)), QOS),
            node.create_subscription(Float64MultiArray, f'{ns}/cnf_controller/internals',
                                     self.on_internals, QOS),
            node.create_subscription(DiagnosticArray, '/diagnostics', self.on_diagnostics,
                                     QOS)]
        self.states = node.create_publisher(
            JointState, f'{ns}/joint_states',
            QoSProfile(depth=100, reliability=state_reliability))
        self.references = node.create_publisher(JointTrajectory, f'{ns}/joint_reference', QOS)
        self.entities += [self.states, self.references]
        self.stamp_ns = time.time_ns()

    def close(self):
        for entity in self.entities:
            if hasattr(entity, 'publish'):
                self.node.destroy_publisher(entity)
            else:
                self.node.destroy_subscription(entity)

    def on_internals(self, msg):
        self.internals.append(list(msg.data))
        self.labels.append(msg.layout.dim[0].label)

    def on_diagnostics(self, msg):
        for status in msg.status:
            if not status.name.startswith('cnf_controller: '):
                continue
            entry = (status.level, status.message, {kv.key: kv.value for kv in status.values})
            (self.models if status.name.endswith(': model') else self.watchdogs).append(entry)

    def spin_until(self, condition, timeout, explain=lambda: ''):
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out; {explain()}'
            self.executor.spin_once(timeout_sec=0.005)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def send(self, names=BROADCAST, q=Q, reference=True, joints=UR5E_JOINTS):
        """One reference point (q_d = 0) and one joint state, 2 ms after the last ones."""
        self.stamp_ns += 2_000_000
        stamp = divmod(self.stamp_ns, 1_000_000_000)
        if reference:
            msg = JointTrajectory(joint_names=list(joints), points=[
                JointTrajectoryPoint(positions=[0.0] * len(joints))])
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
            self.references.publish(msg)
        # NaN where the broadcaster has no interface: no effort, no gripper velocity
        msg = JointState(name=list(names), position=[q.get(n, 0.0) for n in names],
                         velocity=[0.0 if n in q else float('nan') for n in names],
                         effort=[float('nan')] * len(names))
        msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
        self.states.publish(msg)

    def feed(self, seconds, **send):
        """Send a state (and reference) every 2 ms for ``seconds``, spinning between."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send(**send)
            self.spin_for(0.002)

    def feed_until(self, condition, timeout, explain=lambda: '', **send):
        """
        Send a state (and reference) every 2 ms until ``condition()``; fail after ``timeout``.

        For a count of answers: a fixed feed could end inside a stall of this process
        (the controller's 50 ms watchdog then holds zero effort and the law's internals
        stop), which says nothing of the controller.
        """
        deadline = time.monotonic() + timeout
        while not condition():
            assert time.monotonic() < deadline, f'timed out; {explain()}'
            self.send(**send)
            self.spin_for(0.002)

    def wait_matched(self, timeout=30, reference=True):
        # (the reference is subscribed to at configure)
        self.spin_until(lambda: self.states.get_subscription_count() > 0
                        and (self.references.get_subscription_count() > 0 or not reference)
                        and self.entities[0].get_publisher_count() > 0, timeout)


@contextlib.contextmanager
def controller_here(ns, parameters, state_reliability=ReliabilityPolicy.RELIABLE,
                    activate=True):
    """Yield a Probe of a ControllerNode built here, activated as a spawner does."""
    from cnf_fuzzy_ros.ros.controller_node import ControllerNode
    for node, executor in in_process_node(f'probe_{ns.strip("/")}'):
        controller = ControllerNode(
            context=node.context, namespace=ns,
            parameter_overrides=[Parameter(k, value=v) for k, v in {
                # realtime: every step's internals, which the checks count
                'simulation.realtime_diagnostics_decimation': 1, **parameters}.items()])
        executor.add_node(controller)
        if activate:
            activate_controller(node, executor, ns)
        probe = Probe(node, executor, ns, state_reliability)
        probe.controller = controller
        probe.lifecycle = LifecycleClient(node, f'{ns}/cnf_controller')
        try:
            yield probe
        finally:
            probe.close()
            executor.remove_node(controller)
            controller.destroy_node()


# -- no valid model: configure refused, nothing published, the problem named ---------------
@pytest.mark.parametrize('case, parameters, words', [
    ('missing_file', {'model.urdf': '/nonexistent/arm.urdf'},
     ["'model.urdf'", '/nonexistent/arm.urdf', 'no such file']),
    ('unparsable', {'robot_description': '<robot name="arm"><link'},
     ["'robot_description'", 'not well-formed']),
    ('unknown_joint', {'joints': ['shoulder_pan_joint', 'tool_joint']},
     ["'tool_joint'", 'not actuated']),
    ('zero_effort', {'robot_description': read(UR5E).replace('effort="28"', 'effort="0"', 1)},
     ["'wrist_1_joint'", "'control.torque_limit'", 'effort']),
    ('no_actuated_joint', {'robot_description': NO_ACTUATED_JOINT},
     ["'robot_description'", 'no actuated joint']),
    ('no_urdf_yet', {}, ["'robot_description'", 'topic']),
])
def test_without_a_valid_model_configure_is_refused_nothing_is_sent_and_the_problem_named(
        case, parameters, words):
    parameters = {'model.source': 'urdf', **parameters}
    if case == 'unknown_joint':
        parameters['robot_description'] = read(UR5E)
    with controller_here(f'/no_model_{case}', parameters, activate=False) as probe:
        probe.wait_matched(reference=False)
        assert probe.lifecycle.wait_ready(probe.executor, 30)
        assert probe.lifecycle.transition(probe.executor, 'configure') == \
            (False, 'unconfigured')
        probe.feed(0.4, names=UR5E_JOINTS)
        # /diagnostics at 1 Hz: the states came, counted without a model
        probe.spin_until(lambda: probe.models and int(
            probe.models[-1][2]['states_without_model']) > 0, 5)
        assert probe.commands == [] and probe.internals == []   # unconfigured: nothing
        level, message, values = probe.models[-1]
        assert level == ERROR and message.startswith('unconfigured, no model, nothing '
                                                     'published: ')
        for word in words:
            assert word in message, message
        assert '\n' not in message
        assert int(values['states_without_model']) > 0
        assert values['lifecycle_state'] == 'unconfigured'


# -- the robot_description topic --------------------------------------------------------
def controller_argv(*ros_args):
    return [sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node', '--ros-args',
            '-p', 'model.source:=urdf',
            # realtime: every step's internals, which the checks count
            '-p', 'simulation.realtime_diagnostics_decimation:=1', *ros_args]


@pytest.fixture
def ros():
    yield from in_process_node('test_urdf_controller')


def assert_ur5e_commands(probe, since):
    """Check that the law drives: 6 torques within the URDF's effort limits, 6-joint internals."""
    commands = probe.commands[since:]
    assert commands and all(len(c) == 6 for c in commands)
    assert any(c != (0.0,) * 6 for c in commands)
    assert all(abs(v) <= limit for c in commands for v, limit in zip(c, UR5E_EFFORT))
    assert probe.labels and set(probe.labels) == {internals_label(6)}
    assert len(probe.internals[-1]) == len(internals_fields(6))


def test_urdf_from_the_topic_and_a_urdf_that_changes_on_it(ros, ros_env, spawn):
    node, executor = ros
    ns = '/urdf_topic'
    proc = spawn(controller_argv('-r', f'__ns:={ns}'), ros_env, cwd=REPO_ROOT)
    probe = Probe(node, executor, ns)
    try:
        wait_for_log(spawn, proc, 'no valid model')
        probe.wait_matched(reference=False)
        # before the URDF: configure refused, nothing sent; ERROR naming the topic
        lifecycle = LifecycleClient(node, f'{ns}/cnf_controller')
        assert lifecycle.wait_ready(executor, 30)
        assert lifecycle.transition(executor, 'configure') == (False, 'unconfigured')
        probe.feed(0.3, names=UR5E_JOINTS)
        probe.spin_until(lambda: probe.models, 5)
        assert probe.commands == []
        assert probe.models[-1][0] == ERROR and 'robot_description' in probe.models[-1][1]
        # robot_state_publisher's way: published once, transient local
        description = node.create_publisher(String, f'{ns}/robot_description', LATCHED)
        probe.entities.append(description)
        description.publish(String(data=read(UR5E)))
        # the spawner asks again once the URDF is there
        probe.spin_until(lambda: lifecycle.transition(executor, 'configure')[0], 20)
        assert lifecycle.transition(executor, 'activate') == (True, 'active')
        probe.wait_matched()
        wait_for_log(spawn, proc, f'joints {UR5E_JOINTS}')
        since = len(probe.commands)
        # broadcaster order, an extra joint, NaN efforts
        probe.feed_until(lambda: len(probe.internals) > 50, 10, lambda: spawn.read_log(proc))
        assert_ur5e_commands(probe, since)
        probe.spin_until(lambda: probe.models[-1][0] == OK, 5)
        assert probe.models[-1][2]['joints'] == ','.join(UR5E_JOINTS)
        # another arm on the topic: refused, the UR5e model kept (WARN says why)
        description.publish(String(data=read(PAPER_ARM)))
        probe.feed(0.3)
        probe.spin_until(lambda: probe.models[-1][0] == WARN, 5, lambda: spawn.read_log(proc))
        level, message, values = probe.models[-1]
        assert 'refused' in message and "['joint1', 'joint2']" in message, message
        assert values['model_changes_refused'] == '1'
        since = len(probe.commands)
        probe.feed_until(lambda: len(probe.commands) > since + 20, 5)
        assert_ur5e_commands(probe, since)
        # the same joints, other masses: taken, the model rebuilt and theta kept
        theta_norm = internals_index(6)['theta_norm']
        before = probe.internals[-1][theta_norm]
        count = len(probe.internals)
        description.publish(String(data=heavier_ur5e()))
        wait_for_log(spawn, proc, 'model rebuilt, theta kept')
        probe.feed_until(lambda: len(probe.internals) > count + 20, 5,
                         lambda: spawn.read_log(proc)[-3000:])
        # theta after the rebuild carries on from where it was (theta(0) is sqrt(20))
        after = probe.internals[count + 10][theta_norm]
        print(f'theta norm {before:.6g} before the rebuild, {after:.6g} after '
              f'(theta(0): {20 ** 0.5:.6g})')
        assert abs(before - 20 ** 0.5) > 0.1
        # kept: 10 ticks of the law move it a little (about 7 % in a CI run); a reset
        # would put it back at theta(0), the whole distance away
        assert abs(after - before) < 0.25 * abs(before - 20 ** 0.5)
        probe.spin_until(lambda: probe.models[-1][0] == OK, 5)
        assert probe.models[-1][2]['model_rebuilds'] == '1'
    finally:
        probe.close()
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
    log = spawn.read_log(proc)
    assert 'Traceback' not in log, log
    assert 'deactivated: safe output (0.0, 0.0, 0.0, 0.0, 0.0, 0.0) sent once' in log


# -- the robot_description parameter ----------------------------------------------------
def test_urdf_from_the_parameter_name_mismatch_and_runtime_changes(ros, ros_env, spawn,
                                                                   tmp_path):
    node, executor = ros
    ns = '/urdf_parameter'
    # as a launch file passes robot_description: the URDF text in a parameter file
    params = tmp_path / 'arm.yaml'
    params.write_text(yaml.safe_dump({'/**': {'ros__parameters': {
        'robot_description': read(UR5E)}}}))
    proc = spawn(controller_argv('--params-file', str(params), '-r', f'__ns:={ns}'),
                 ros_env, cwd=REPO_ROOT)
    probe = Probe(node, executor, ns)
    try:
        activate_controller(node, executor, ns)   # as a spawner: configure, activate
        wait_for_log(spawn, proc, f'joints {UR5E_JOINTS}')
        probe.wait_matched()
        probe.feed_until(lambda: len(probe.internals) > 50, 10, lambda: spawn.read_log(proc))
        assert_ur5e_commands(probe, 0)
        # a joint state without elbow_joint (a driver of another arm): refused, named
        count = len(probe.commands)
        others = [n for n in BROADCAST if n != 'elbow_joint'] + ['elbow']
        probe.feed(0.2, names=others)
        wait_for_log(spawn, proc, "has no joint 'elbow_joint'")
        probe.spin_for(0.1)
        log = spawn.read_log(proc)
        assert 'missing_joint' in log and f"the controller's joints are {UR5E_JOINTS}" in log
        # realtime: the watchdog engages and sends zero effort, never the law's torque
        assert all(c == (0.0,) * 6 for c in probe.commands[count + 5:])
        probe.spin_until(lambda: probe.watchdogs and int(probe.watchdogs[-1][2].get(
            'rejected /joint_states missing_joint', 0)) > 10, 5)
        # runtime: another arm's URDF, and a broken one, refused; the same joints taken
        client = AsyncParameterClient(node, f'{ns}/cnf_controller')
        assert client.wait_for_services(timeout_sec=10)

        def set_description(text):
            future = client.set_parameters([Parameter('robot_description', value=text)])
            probe.spin_until(future.done, 10)
            return future.result().results[0]
        result = set_description(read(PAPER_ARM))
        assert not result.successful and 'joints would change' in result.reason, result
        probe.spin_until(lambda: probe.models[-1][0] == WARN, 5)
        assert 'change of parameter robot_description refused' in probe.models[-1][1]
        result = set_description('<robot')
        assert not result.successful and "'robot_description'" in result.reason, result
        result = set_description(heavier_ur5e())
        assert result.successful, result.reason
        wait_for_log(spawn, proc, 'model rebuilt, theta kept')
        since = len(probe.commands)
        probe.feed_until(lambda: len(probe.commands) > since + 30, 5)
        assert_ur5e_commands(probe, since)
        probe.spin_until(lambda: probe.models[-1][0] == OK, 5)
    finally:
        probe.close()
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
    assert 'Traceback' not in spawn.read_log(proc)


# -- input.joint_states_reliability -----------------------------------------------------
@pytest.mark.parametrize('reliability', ['best_effort', 'reliable'])
def test_a_best_effort_driver_needs_the_best_effort_parameter(reliability):
    """A driver publishing sensor-data QoS (best effort) against each setting."""
    parameters = {'model.source': 'urdf', 'model.urdf': UR5E,
                  'input.joint_states_reliability': reliability}
    with controller_here(f'/reliability_{reliability}', parameters,
                         state_reliability=ReliabilityPolicy.BEST_EFFORT) as probe:
        probe.spin_until(lambda: probe.references.get_subscription_count() > 0, 10)
        probe.feed(0.5)
        probe.spin_until(lambda: probe.models, 5)
        if reliability == 'best_effort':
            probe.feed_until(lambda: len(probe.internals) > 50, 5)
            assert_ur5e_commands(probe, 0)
            assert probe.states.get_subscription_count() == 1
        else:
            # DDS never matches a reliable reader with a best-effort writer: no state, no
            # command; the node says so and names the parameter (the event counts it)
            probe.spin_until(lambda: int(probe.models[-1][2][
                'incompatible_joint_states_qos']) > 0, 5)
            assert probe.states.get_subscription_count() == 0
            assert probe.internals == [] and probe.commands == []
