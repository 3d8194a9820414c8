"""
Safe by default: cnf_controller with only config/paper.yaml has its watchdog armed.

A new user swaps the simulator for a real driver and starts the controller with the
shipped parameter file and nothing else.  When the driver stops its joint states, the
controller must publish zero effort within 2 x watchdog.timeout of the last state.
"""

import os
import re
import sys
import time

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, wait_for_log
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = pytest.mark.ros

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PAPER_YAML = os.path.join(REPO_ROOT, 'config', 'paper.yaml')
SUPPORT = os.path.join(REPO_ROOT, 'test', 'support')
QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
#: Commands of closed-loop control before the stand-in driver stops (0.5 s at 1 kHz).
COMMANDS_BEFORE_STOP = 500


def paper_watchdog_timeout():
    """watchdog.timeout as the shipped file sets it (read from the file, not the schema)."""
    with open(PAPER_YAML, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    return float(document['/**']['ros__parameters']['watchdog']['timeout'])


@pytest.fixture
def ros():
    yield from in_process_node('test_safe_default')


def test_controller_with_only_the_shipped_file_zeroes_the_effort_when_states_stop(
        ros, ros_env, spawn):
    node, executor = ros
    timeout = paper_watchdog_timeout()
    commands = []   # (time.time_ns() at arrival, command)
    subscription = node.create_subscription(
        Float64MultiArray, '/effort_controller/commands',
        lambda m: commands.append((time.time_ns(), tuple(m.data))), QOS)
    # the reference on wall time, as the driver's stamps are
    spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.trajectory_node', '--ros-args',
           '--params-file', PAPER_YAML], ros_env, cwd=REPO_ROOT)
    controller = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.controller_node',
                        '--ros-args', '--params-file', PAPER_YAML], ros_env, cwd=REPO_ROOT)
    activate_controller(node, executor)   # as ros2_control's spawner: configure, activate
    wait_for_log(spawn, controller, 'watchdog')
    log = spawn.read_log(controller)
    assert '(realtime)' in log and 'report only' not in log, log

    def spin_until(condition, timeout_s, explain):
        # spin all along: a command's arrival time is taken in its callback
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f'{explain}; controller log:\n' \
                + spawn.read_log(controller)[-2000:]
            executor.spin_once(timeout_sec=0.005)
    # this test hears the controller before the driver starts (and stops)
    spin_until(lambda: subscription.get_publisher_count() > 0, 30, 'no command publisher')
    settle = time.monotonic() + 0.5
    spin_until(lambda: time.monotonic() > settle, 1, '')
    driver = spawn([sys.executable, os.path.join(SUPPORT, 'driver_standin.py'),
                    '--stop-after-commands', str(COMMANDS_BEFORE_STOP)], ros_env, cwd=REPO_ROOT)
    spin_until(lambda: 'joint states stopped' in spawn.read_log(driver), 60,
               'the driver never got its commands')
    last_sent_ns = int(re.search(r'last state sent at (\d+) ns',
                                 spawn.read_log(driver)).group(1))

    def zero_after_stop():
        return next((t for t, c in commands if t > last_sent_ns and c == (0.0, 0.0)), None)
    spin_until(lambda: zero_after_stop() is not None, 10,
               f'no zero effort after the last state ({len(commands)} commands)')
    delay = (zero_after_stop() - last_sent_ns) / 1e9
    print(f'zero effort {delay * 1e3:.1f} ms after the last joint state '
          f'(watchdog.timeout {timeout * 1e3:g} ms)')
    # the loop ran: the law's torque came before the stop
    assert any(c != (0.0, 0.0) for t, c in commands if t <= last_sent_ns)
    assert delay <= 2.0 * timeout, f'zero effort {delay:.3f} s after the last state'
    wait_for_log(spawn, controller, 'watchdog engaged: joint states older than')
    assert 'publishing zero effort' in spawn.read_log(controller)
