"""
The controller node's safety services over DDS, on this run's own ROS domain.

The theta file at configure (missing, corrupt, incompatible), the ~/reset_adaptation
Trigger service, a runtime parameter change that keeps theta, the gravity-hold safe
output when the inputs stop, and the safe output once at shutdown (it deactivates).
"""

import json
import math
import sys
import time

from cnf_fuzzy_ros.control.controllers import TrackingController
from cnf_fuzzy_ros.safety.adaptive_state import save_theta
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, wait_for_log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
THETA0_NORM = math.sqrt(20.0)


def controller_argv(*ros_args):
    return [sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node', '--ros-args',
            '-p', 'simulation.mode:=realtime',
            # every step's internals: the checks read theta from them
            '-p', 'simulation.realtime_diagnostics_decimation:=1', *ros_args]


#: case -> (theta file content, None: a valid file of other joints; words of the refusal)
UNUSABLE_THETA_FILES = {
    'not_json': ('{', 'not valid JSON'),
    'other_joints': (None, "joints is ['a', 'b']"),
}


def test_an_unusable_theta_file_refuses_configure_with_the_reason(ros, ros_env, spawn,
                                                                  tmp_path):
    """Each case in its own controller process; all start at once (start-up is most of it)."""
    from cnf_fuzzy_ros.ros.lifecycle_client import LifecycleClient
    node, executor = ros
    procs = {}
    for case, (content, _) in UNUSABLE_THETA_FILES.items():
        path = tmp_path / f'{case}.json'
        if content is None:
            save_theta(str(path), TrackingController('cnf_af2'), ['a', 'b'])
        else:
            path.write_text(content)
        procs[case] = spawn(controller_argv('-p', f'adaptive.theta_file:={path}',
                                            '-r', f'__ns:=/theta_{case}'), ros_env)
    for case, proc in procs.items():
        client = LifecycleClient(node, f'/theta_{case}/cnf_controller')
        assert client.wait_ready(executor, 60), case
        # configure loads the theta file: refused with the reason, still unconfigured
        assert client.transition(executor, 'configure', 120) == (False, 'unconfigured'), case
        wait_for_log(spawn, proc, "configure refused: parameter 'adaptive.theta_file'")
        log = spawn.read_log(proc)
        words = UNUSABLE_THETA_FILES[case][1]
        assert 'Traceback' not in log and words in log, (case, log)
        spawn.stop(proc)
        assert proc.wait(timeout=20) == 0, (case, spawn.read_log(proc))


@pytest.fixture
def ros():
    yield from in_process_node('test_controller_safety')


def spin_until(executor, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'timed out'
        executor.spin_once(timeout_sec=0.01)


def test_reset_service_runtime_change_gravity_hold_and_shutdown_zero(
        ros, ros_env, spawn, tmp_path):
    """Drive the controller by hand: learn, change gamma, reset, stop the inputs, stop."""
    node, executor = ros
    ns = '/safety'
    theta_file = tmp_path / 'theta.json'
    proc = spawn(controller_argv('-r', f'__ns:={ns}', '-p', 'watchdog.safe_output:=gravity',
                                 '-p', f'adaptive.theta_file:={theta_file}'), ros_env)
    commands, internals, diagnostics = [], [], []
    node.create_subscription(Float64MultiArray, f'{ns}/effort_controller/commands',
                             lambda m: commands.append(tuple(m.data)), QOS)
    node.create_subscription(Float64MultiArray, f'{ns}/cnf_controller/internals',
                             lambda m: internals.append(list(m.data)), QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, QOS)
    states = node.create_publisher(JointState, f'{ns}/joint_states', QOS)
    references = node.create_publisher(JointTrajectory, f'{ns}/joint_reference', QOS)
    reset = node.create_client(Trigger, f'{ns}/cnf_controller/reset_adaptation')
    activate_controller(node, executor, ns)   # as a spawner: configure, activate
    wait_for_log(spawn, proc, 'starting from theta(0)')
    spin_until(executor, lambda: states.get_subscription_count() and
               references.get_subscription_count() and reset.service_is_ready(), 30)
    settle = time.monotonic() + 0.3
    spin_until(executor, lambda: time.monotonic() > settle, 1)
    q = (0.3, 0.2)
    start = time.time_ns()

    def feed(steps, k0):
        for k in range(k0, k0 + steps):
            stamp = divmod(start + k * 2_000_000, 1_000_000_000)
            ref = JointTrajectory(joint_names=['joint1', 'joint2'],
                                  points=[JointTrajectoryPoint(positions=[0.0, 0.0])])
            ref.header.stamp.sec, ref.header.stamp.nanosec = stamp
            references.publish(ref)
            msg = JointState(name=['joint1', 'joint2'], position=list(q), velocity=[0.0, 0.0])
            msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
            states.publish(msg)
            end = time.monotonic() + 0.002
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.0005)
        return k0 + steps

    k = feed(300, 0)
    spin_until(executor, lambda: len(internals) > 200, 10)
    learnt = internals[-1][INTERNALS_INDEX['theta_norm']]
    assert learnt > THETA0_NORM + 1.0       # e = q: theta has moved away from theta(0)
    # a runtime change: applied between steps, theta carried over
    client = AsyncParameterClient(node, f'{ns}/cnf_controller')
    assert client.wait_for_services(timeout_sec=10)
    future = client.set_parameters([Parameter('fuzzy.gamma', value=5.0)])
    spin_until(executor, future.done, 10)
    assert all(r.successful for r in future.result().results)
    before = len(internals)
    k = feed(20, k)
    spin_until(executor, lambda: len(internals) > before + 10, 10)
    after_change = internals[before][INTERNALS_INDEX['theta_norm']]
    assert abs(after_change - learnt) < 0.1 * learnt
    # the Trigger service: theta back to theta(0)
    future = reset.call_async(Trigger.Request())
    spin_until(executor, future.done, 10)
    assert future.result().success and 'theta reset' in future.result().message
    before = len(internals)
    k = feed(20, k)
    spin_until(executor, lambda: len(internals) > before + 10, 10)
    assert abs(internals[before][INTERNALS_INDEX['theta_norm']] - THETA0_NORM) < 0.5
    # inputs stop: the watchdog engages and holds G(q) at the last q, within the limits
    spin_until(executor, lambda: any(s.level == b'\x02' for a in diagnostics
                                     for s in a.status), 5)
    gravity = TrackingController('cnf_af2').gravity_hold(q)
    spin_until(executor, lambda: np.allclose(commands[-1], gravity), 5)
    proc_log = spawn.read_log(proc)
    assert 'watchdog engaged' in proc_log and 'publishing gravity effort' in proc_log
    # shutdown: deactivate first (the safe output, G(q) here, once), theta saved
    before = len(commands)
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
    spin_until(executor, lambda: len(commands) > before, 5)
    assert np.allclose(commands[-1], gravity)
    assert 'deactivated: safe output' in spawn.read_log(proc)
    saved = json.loads(theta_file.read_text())
    assert np.isfinite(np.array(saved['theta'])).all()
    assert 'Traceback' not in spawn.read_log(proc)
