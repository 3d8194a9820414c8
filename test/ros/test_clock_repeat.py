"""
Lockstep with a trajectory generator that joins after the first window's ticks.

The plant and the controller run; this process gives the controller the reference up to
0.1 s (one window, as the generator's first does), so the loop reaches the state at
0.101 s and waits there for a reference that only a later window holds.  Only then does
the trajectory generator start: every /clock tick up to 0.1 s is gone, and the plant
publishes no new one while it waits.  The plant sends its newest tick again to a state
unanswered for sim.plant_session.CLOCK_REPEAT_S once /clock has a subscriber that the tick
missed, so the generator sends the window the state needs and the run ends with no
missed period.  Without that the plant would hold each
state for simulation.lockstep_timeout (30 s here) and the run could not end in time.
"""

import re
import time

from cnf_fuzzy_ros.orchestration.node_processes import node_command
from cnf_fuzzy_ros.orchestration.plant_probe import whole_run_window
from cnf_fuzzy_ros.wire import topic_contract as tc
from cnf_fuzzy_ros.wire.topic_contract import stamp_ns
import pytest
from ros_isolation import activate_controller, in_process_node, spin_until

pytestmark = pytest.mark.ros

RUN_S = 0.3
MS = 1_000_000


def test_a_generator_that_missed_the_ticks_gets_the_newest_one_again(spawn, ros_env):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    plant = spawn(node_command('plant_node', None, {
        'simulation.mode': 'lockstep', 'simulation.stop_time': RUN_S, 'use_sim_time': True,
        'simulation.wait_for_subscribers': 2,   # the controller and this process
        'simulation.lockstep_timeout': 30.0}), env=ros_env)
    controller = spawn(node_command('controller_node', None, {
        'simulation.mode': 'lockstep', 'control.controller': 'cnf', 'use_sim_time': False}),
        env=ros_env)
    states = []
    keep_all = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    for node, executor in in_process_node('clock_repeat_run'):
        activate_controller(node, executor)   # as a spawner: configure, activate
        node.create_subscription(JointState, tc.JOINT_STATES, lambda m: states.append(
            stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec)), keep_all)
        reference = node.create_publisher(JointTrajectory, tc.JOINT_REFERENCE.lstrip('/'),
                                          keep_all)

        def explain():
            return (f'{len(states)} states, the newest {max(states, default=None)} ns; '
                    f'plant: {spawn.read_log(plant)}; controller: {spawn.read_log(controller)}')
        spin_until(executor, lambda: reference.get_subscription_count() > 0, 60, explain)
        window = whole_run_window(None, 0.1)
        del window.points[101:]                     # t = 0 .. 0.1 s, as a first window
        reference.publish(window)
        # the loop runs to 0.101 s and waits there: no point after 0.1 s is known
        spin_until(executor, lambda: 101 * MS in states, 60, explain)
        settle = time.monotonic() + 0.3
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        assert max(states) == 101 * MS, explain()
        started = time.monotonic()
        trajectory = spawn(node_command('trajectory_node', None, {'use_sim_time': True}),
                           env=ros_env)
        spin_until(executor, lambda: 'stop time' in spawn.read_log(plant), 25,
                   lambda: explain() + f'; generator: {spawn.read_log(trajectory)}')
        took = time.monotonic() - started
        spin_until(executor, lambda: len(set(states)) >= 300, 10, explain)   # still queued
    log = spawn.read_log(plant)
    summary = re.search(r'(\d+) periods, (\d+) answered, (\d+) missed', log)
    assert summary is not None, log
    periods, answered, missed = map(int, summary.groups())
    assert (periods, answered, missed) == (300, 300, 0), log
    assert sorted(set(states)) == [k * MS for k in range(300)], explain()
    assert 'lockstep: the state at t = 0.1010 s waits' in log, log
    assert took < 25, took
