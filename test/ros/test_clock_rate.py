"""
The three nodes over DDS with /clock at simulation.clock_rate (default 100 Hz).

plant_sim, trajectory_generator and cnf_controller run as processes, as the bringup
starts them (the generator on the plant's /clock, the controller on wall time), for
RUN_S of simulated time.  This process takes every /clock, reference and joint state.
Oracles, written out here: the ticks every 10 ms of simulated time (1 ms at 1 kHz); the
windows at the first tick and every 50 ms after, the single points every grid point
one ahead; lockstep states equal to the offline simulator's (sim.simulation), bit for
bit; in realtime each step's q_d the sine's sample at the state's stamp (the stored
point: windows arrived in time).  The package's bag rule
(bags.completeness.expected_counts) must give the same counts.  Single points on a
clock sparser than their grid are refused at start, with one line.
"""

import time

from cnf_fuzzy_ros.bags.completeness import expected_counts, RunRates
from cnf_fuzzy_ros.model.reference import Reference
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.orchestration.node_processes import node_command
from cnf_fuzzy_ros.sim.simulation import simulate
from cnf_fuzzy_ros.wire import topic_contract as tc
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX, stamp_ns
import numpy as np
import pytest
from ros_isolation import activate_controller, in_process_node

pytestmark = pytest.mark.ros

RUN_S = 0.3
MS = 1_000_000
CONTROLLER = 'cnf_af2'


def _run(spawn, ros_env, mode, window_duration, clock=None):
    """
    Run the three nodes; return (received {topic: [...]}, the plant's log).

    ``clock``: simulation.clock_rate of the plant and the generator (None: the default).
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory
    sim_time = {'use_sim_time': True,
                **({} if clock is None else {'simulation.clock_rate': float(clock)})}
    reference = {'reference.window_duration': window_duration}
    plant = spawn(node_command('plant_node', None, {
        'simulation.mode': mode, 'simulation.stop_time': RUN_S, **sim_time,
        'simulation.paused': True,
        'simulation.wait_for_subscribers': 2}), env=ros_env)   # the controller and this
    trajectory = spawn(node_command('trajectory_node', None, {**sim_time, **reference}),
                       env=ros_env)
    controller = spawn(node_command('controller_node', None, {
        'simulation.mode': mode, 'control.controller': CONTROLLER, 'use_sim_time': False,
        'simulation.realtime_diagnostics_decimation': 1,
        'simulation.wait_for_internals_subscribers': 1}), env=ros_env)
    periods = int(round(RUN_S * 1e3))
    got = {tc.CLOCK: [], tc.JOINT_REFERENCE: [], tc.JOINT_STATES: [],
           tc.CONTROLLER_INTERNALS: []}
    for node, executor in in_process_node('clock_rate_run'):
        activate_controller(node, executor)   # as a spawner: configure, activate
        keep_all = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Clock, tc.CLOCK, lambda m: got[tc.CLOCK].append(
            stamp_ns(m.clock.sec, m.clock.nanosec)), keep_all)
        node.create_subscription(JointTrajectory, tc.JOINT_REFERENCE, lambda m: got[
            tc.JOINT_REFERENCE].append((stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec),
                                        len(m.points))), keep_all)
        node.create_subscription(JointState, tc.JOINT_STATES, lambda m: got[
            tc.JOINT_STATES].append((stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec),
                                     tuple(m.position), tuple(m.velocity))), keep_all)
        node.create_subscription(Float64MultiArray, tc.CONTROLLER_INTERNALS, lambda m: got[
            tc.CONTROLLER_INTERNALS].append(tuple(m.data)), keep_all)
        deadline = time.monotonic() + 90.0
        # The plant starts paused and is released once the controller reports a reference
        # (its /diagnostics): a controller whose subscription has not matched the
        # generator's publisher at t_0 misses the first points (the bringup waits a
        # settling time instead).  This process must hold a reference too: its own
        # subscription can match the generator's publisher later than the controller's
        # (volatile: it would miss the windows sent before; a CI run under load got only
        # the generator's re-send at 290 ms); the generator re-sends the current window
        # to a new subscriber, so its arrival shows the match from the writer's side.
        referenced = []
        node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: referenced.extend(
            True for status in m.status if status.name.endswith('input watchdog') and any(
                kv.key == 'reference_age_s' and kv.value for kv in status.values)), keep_all)
        release = None
        client = AsyncParameterClient(node, '/plant_sim')
        while release is None or not release.done():
            for proc in (plant, trajectory, controller):
                assert proc.poll() is None, spawn.read_log(proc)
            assert time.monotonic() < deadline, spawn.read_log(controller)
            executor.spin_once(timeout_sec=0.05)
            if release is None and referenced and got[tc.JOINT_REFERENCE] \
                    and client.services_are_ready():
                release = client.set_parameters([Parameter('simulation.paused', value=False)])
        assert release.result().results[0].successful
        last_reference_ms = max(_expected_reference(window_duration, periods))

        def received():
            """Every state, tick and the last reference; the internals of the last state."""
            return (len(got[tc.JOINT_STATES]) >= periods
                    and len(got[tc.CLOCK]) >= len(range(0, periods, 10))
                    and any(stamp >= last_reference_ms * MS
                            for stamp, _ in got[tc.JOINT_REFERENCE])
                    # (realtime: a busy controller answers the newest state, not each one)
                    and (len(got[tc.CONTROLLER_INTERNALS]) >= periods if mode == 'lockstep'
                         else any(stamp_ns(row[0], row[1]) == (periods - 1) * MS
                                  for row in got[tc.CONTROLLER_INTERNALS])))
        while 'stop time' not in spawn.read_log(plant) or not received():
            for proc in (plant, trajectory, controller):
                assert proc.poll() is None, spawn.read_log(proc)
            assert time.monotonic() < deadline, (
                {topic: len(v) for topic, v in got.items()}, spawn.read_log(plant),
                spawn.read_log(controller))
            executor.spin_once(timeout_sec=0.01)
        end = time.monotonic() + 0.3   # nothing more is due; take what is still queued
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
    log = spawn.read_log(plant)
    for proc in (plant, trajectory, controller):
        spawn.stop(proc)
    return got, log


def _expected_reference(window_duration, periods):
    """Distinct reference stamps [ms]: windows at 0, 50, ..; single points 0 .. periods."""
    if window_duration:
        return set(range(0, periods, 50))
    return set(range(0, periods + 1))


@pytest.mark.parametrize('mode, window_duration, clock, tick_ms', [
    ('lockstep', 0.1, None, 10),     # the default: 100 Hz
    ('lockstep', 0.0, 1000.0, 1),    # single points need a tick per point
    ('realtime', 0.1, None, 10)])
def test_clock_at_its_rate_carries_the_reference_and_lockstep_equals_offline(
        spawn, ros_env, mode, window_duration, clock, tick_ms):
    got, log = _run(spawn, ros_env, mode, window_duration, clock)
    periods = int(round(RUN_S * 1e3))
    assert f'/clock at {1000 // tick_ms} Hz (every {tick_ms}. period)' in log, log
    # a lockstep state left waiting while /clock gains a subscriber gets its tick again,
    # by design (ros/plant_node.py on_clock_repeat), and the plant logs it (throttled)
    ticks = [t for i, t in enumerate(got[tc.CLOCK]) if i == 0 or t != got[tc.CLOCK][i - 1]]
    if len(ticks) < len(got[tc.CLOCK]):
        assert mode == 'lockstep' and 'again (for a node that joined after that tick)' in log
    assert ticks == [k * MS for k in range(0, periods, tick_ms)]
    states = got[tc.JOINT_STATES]
    assert [stamp for stamp, _, _ in states] == [k * MS for k in range(periods)]
    stamps = {stamp // MS for stamp, _ in got[tc.JOINT_REFERENCE]}
    assert stamps == _expected_reference(window_duration, periods)
    assert {points for _, points in got[tc.JOINT_REFERENCE]} == (
        {101} if window_duration else {1})
    rates = RunRates.of_run(mode, MS, 1, True, 20.0, window_duration,
                            clock_rate=clock or 100.0)
    expected = expected_counts(periods, periods, rates)
    assert (expected[tc.CLOCK], expected[tc.JOINT_REFERENCE]) == (len(ticks), len(stamps))
    if mode == 'lockstep':
        assert ' 0 missed' in log, log   # every state answered by its own command
        offline = simulate(make_config({'control.controller': CONTROLLER}), CONTROLLER,
                           duration=RUN_S).series
        np.testing.assert_array_equal(np.array([q for _, q, _ in states]), offline.q)
        np.testing.assert_array_equal(np.array([w for _, _, w in states]), offline.qdot)
        return
    # realtime: every step on a grid point took that point, from a window in time, to
    # the end of the run
    sample = Reference().sample
    rows = got[tc.CONTROLLER_INTERNALS]
    assert max(stamp_ns(row[0], row[1]) for row in rows) == (periods - 1) * MS
    for row in rows:
        t = stamp_ns(row[0], row[1]) / 1e9
        q_ref = (row[INTERNALS_INDEX['q_ref1']], row[INTERNALS_INDEX['q_ref2']])
        assert q_ref == tuple(sample(round(t * 1e3) * 1e-3)[0]), t


def test_single_points_on_a_clock_sparser_than_their_grid_are_refused_in_one_line(
        spawn, ros_env):
    proc = spawn(node_command('trajectory_node', None, {
        'use_sim_time': True, 'reference.window_duration': 0.0}), env=ros_env)
    assert proc.wait(timeout=60) == 2, spawn.read_log(proc)
    log = spawn.read_log(proc)
    problems = [line for line in log.splitlines() if 'simulation.clock_rate' in line]
    assert len(problems) == 1 and 'Traceback' not in log, log
    assert 'need clock_rate >= reference.publish_rate = 1000 Hz' in problems[0], log
