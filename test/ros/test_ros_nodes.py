"""
The three nodes as real processes over DDS, on this test run's own ROS domain.

Parameters from --params-file and -p (refused at start with a clear message and a
non-zero exit, refused at runtime through the set-parameters callback), remapping with
-r, descriptors, bad inputs and the python -m entry points.
"""

import contextlib
import math
import os
import subprocess
import sys
import time

from cnf_fuzzy_ros.params.parameter_spec import CONTROLLER, PLANT, TRAJECTORY
from cnf_fuzzy_ros.params.schema import SPECS
from cnf_fuzzy_ros.ros.parameters import parameters_markdown
from cnf_fuzzy_ros.wire.topic_contract import INTERNALS_INDEX, stamp_ns
import pytest
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_isolation import activate_controller, in_process_node, lifecycle_cli, ProcessSpawner
from ros_isolation import spin_until, wait_for_log
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
#: Deeper than a whole 3 s run at 1 kHz: a busy test process loses nothing while it
#: catches up (keep-last history would drop the oldest samples).
RUN_QOS = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
RECORDER = 'bag_recorder'
MODULES = {PLANT: 'plant_node', TRAJECTORY: 'trajectory_node', CONTROLLER: 'controller_node',
           RECORDER: 'recorder_node'}
START_TIMEOUT_S = 30.0
REPO_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def node_argv(module, *ros_args):
    return [sys.executable, '-m', f'cnf_fuzzy_ros.ros.{module}', '--ros-args', *ros_args]


@pytest.fixture(scope='module')
def ros():
    """Return an in-process rclpy node and an executor on a private context."""
    yield from in_process_node('test_ros_nodes')


def call(executor, request, timeout=30.0, retry_after=5.0):
    """
    Return the result of ``request()`` (it sends one service call and returns its future).

    A server can answer before its response writer has matched this client's reader (a
    discovery race of ROS 2 services on a loaded machine): that answer is lost, so a
    call without an answer within ``retry_after`` is sent again.  Every request here is
    idempotent (reads, and sets of the same values).
    """
    deadline = time.monotonic() + timeout
    while True:
        future = request()
        resend_at = min(deadline, time.monotonic() + retry_after)
        while not future.done() and time.monotonic() < resend_at:
            executor.spin_once(timeout_sec=0.05)
        if future.done():
            return future.result()
        assert time.monotonic() < deadline, f'no answer to the service call within {timeout:g} s'


def parameter_client(ros, node_name):
    node, executor = ros
    client = AsyncParameterClient(node, node_name)
    assert client.wait_for_services(timeout_sec=START_TIMEOUT_S)
    return client


# -- refused at start -----------------------------------------------------------------
@pytest.mark.parametrize('module, ros_args, words', [
    ('controller_node', ['-p', 'control.alpha:=-1.0'], ["'control.alpha'", '> 0']),
    ('controller_node', ['-p', 'control.controller:=pid'],
     ["'control.controller'", 'one of cnf, af, cnf_af1, cnf_af2']),
    ('controller_node', ['-p', 'control.lyapunov_q:=[1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0,'
                         ' 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]'],
     ["'control.lyapunov_q'", 'positive definite']),
    # (a per-joint parameter takes an integer: it is dynamically typed)
    ('controller_node', ['-p', 'fuzzy.gamma:=20'], ["'fuzzy.gamma'", 'floating-point']),
    ('controller_node', ['-p', 'fuzzy.centers:=[0.0, 1.0]'], ["'fuzzy.centers'", '5']),
    ('plant_node', ['-p', 'control.torque_limit:=[100.0, .nan]'],
     ["'control.torque_limit'", 'finite']),
    ('plant_node', ['-p', 'simulation.mode:=fast'], ["'simulation.mode'", 'lockstep, realtime']),
    ('trajectory_node', ['-p', 'reference.mode:=ramp'], ["'reference.mode'", 'sine, step']),
    ('plant_node', ['-p', 'thread_priority:=100'], ["'thread_priority'", '<= 99']),
])
def test_bad_parameter_is_refused_at_start_with_a_clear_message(
        ros_env, module, ros_args, words):
    proc = subprocess.run(node_argv(module, *ros_args), env=ros_env, capture_output=True,
                          text=True, timeout=60)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 2, output
    assert 'Traceback' not in output, output
    lines = [line for line in output.splitlines() if 'refusing to start' in line]
    assert len(lines) == 1, output
    for word in words:
        assert word in lines[0], lines[0]


def test_bad_parameter_file_is_refused(ros_env, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('cnf_controller:\n  ros__parameters:\n    fuzzy:\n      gamma: -2.0\n'
                    '    control:\n      accel_limit: [47.5, -1.0]\n')
    proc = subprocess.run(node_argv('controller_node', '--params-file', str(path)),
                          env=ros_env, capture_output=True, text=True, timeout=60)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 2 and 'Traceback' not in output, output
    assert "'fuzzy.gamma'" in output and "'control.accel_limit'" in output, output


# -- params file, descriptors and runtime changes --------------------------------------
@pytest.fixture(scope='module')
def controller_from_file(tmp_path_factory, ros_env):
    """Run cnf_controller with a params file: '/**' values plus a node section."""
    path = tmp_path_factory.mktemp('params') / 'custom.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    control:\n      alpha: 4.0\n      controller: cnf\n'
        '    joints: [shoulder, elbow]\n'
        'cnf_controller:\n  ros__parameters:\n    fuzzy:\n      gamma: 35.0\n')
    spawner = ProcessSpawner(tmp_path_factory.mktemp('controller_logs'))
    proc = spawner(node_argv('controller_node', '--params-file', str(path),
                             '-p', 'control.rho_decay:=[50.0, 40.0]'), ros_env)
    try:
        lifecycle_cli(ros_env, '/cnf_controller', 'configure', 'activate')   # a spawner
        # the file names no simulation.mode: the safe default, realtime
        wait_for_log(spawner, proc, '[cnf_controller]: cnf (realtime)')
        yield proc
    finally:
        spawner.close()


def test_params_file_and_command_line_values_are_loaded(ros, controller_from_file):
    node, executor = ros
    client = parameter_client(ros, CONTROLLER)
    names = ['control.alpha', 'control.controller', 'joints', 'fuzzy.gamma',
             'control.rho_decay', 'fuzzy.width']
    values = call(executor, lambda: client.get_parameters(names)).values
    got = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
    assert got['control.alpha'] == 4.0
    assert got['control.controller'] == 'cnf'
    assert list(got['joints']) == ['shoulder', 'elbow']
    assert got['fuzzy.gamma'] == 35.0
    assert list(got['control.rho_decay']) == [50.0, 40.0]
    assert got['fuzzy.width'] == pytest.approx(math.pi / 24)


def test_parameters_are_declared_with_descriptors_from_the_schema(ros, controller_from_file):
    node, executor = ros
    client = parameter_client(ros, CONTROLLER)
    names = ['control.alpha', 'control.torque_limit', 'simulation.mode']
    descriptors = call(executor, lambda: client.describe_parameters(names)).descriptors
    alpha, torque, mode = descriptors
    assert '[1/s]' in alpha.description
    assert alpha.additional_constraints.startswith('rule: ') and '> 0' in \
        alpha.additional_constraints
    assert alpha.floating_point_range[0].from_value == 0.0
    assert math.isinf(alpha.floating_point_range[0].to_value)
    assert SPECS['control.torque_limit'].description in torque.description
    assert mode.read_only and 'one of lockstep, realtime' in mode.additional_constraints


@pytest.mark.parametrize('name, value, words', [
    # the descriptor's range is checked first (rclpy's message), then the schema's rule
    ('control.alpha', -1.0, ['control.alpha', 'out of range']),
    ('control.alpha', 0.0, ["'control.alpha'", 'must be > 0']),
    ('control.accel_limit', [47.5, -1.0], ["'control.accel_limit'[1]", 'must be > 0']),
    ('control.controller', 'lqr', ['one of cnf, af, cnf_af1, cnf_af2']),
    ('control.lyapunov_q', [1.0] * 16, ['positive definite']),
    ('simulation.mode', 'lockstep', ['read-only']),
])
def test_bad_runtime_change_is_refused_with_the_rule(ros, controller_from_file, name, value,
                                                     words):
    node, executor = ros
    client = parameter_client(ros, CONTROLLER)
    result = call(executor,
                  lambda: client.set_parameters([Parameter(name, value=value)])).results[0]
    assert not result.successful
    for word in words:
        assert word in result.reason, result.reason


def test_good_runtime_change_is_applied(ros, controller_from_file):
    node, executor = ros
    client = parameter_client(ros, CONTROLLER)
    result = call(executor, lambda: client.set_parameters(
        [Parameter('fuzzy.gamma', value=40.0), Parameter('control.controller',
                                                         value='cnf_af2')])).results
    assert all(r.successful for r in result), result
    values = call(executor, lambda: client.get_parameters(['fuzzy.gamma'])).values
    assert values[0].double_value == 40.0


def test_plant_refuses_and_applies_runtime_changes(ros, ros_env, spawn):
    """The plant's parameter services work on its executor; a change rebuilds the arm."""
    node, executor = ros
    proc = spawn(node_argv('plant_node', '-r', '__ns:=/plant_params'), ros_env)
    wait_for_log(spawn, proc, 'waiting for')
    client = AsyncParameterClient(node, '/plant_params/plant_sim')
    assert client.wait_for_services(timeout_sec=START_TIMEOUT_S)
    bad = call(executor, lambda: client.set_parameters(
        [Parameter('model.inertia_a3', value=3.0)])).results[0]
    assert not bad.successful and 'positive definite' in bad.reason, bad.reason
    good = call(executor, lambda: client.set_parameters(
        [Parameter('uncertainty.viscous', value=[10.0, 12.0])])).results[0]
    assert good.successful, good.reason
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0
    assert 'parameters changed: uncertainty.viscous' in spawn.read_log(proc)


# -- remapping, bad inputs, joints by name ---------------------------------------------
def test_remapped_closed_loop_tracks_and_leaves_the_default_topics_alone(ros, ros_env, spawn,
                                                                         tmp_path):
    """Every topic of the three nodes remapped into /arm; the loop runs there only."""
    node, executor = ros
    remaps = ['-r', '/joint_states:=/arm/joint_states',
              '-r', 'effort_controller/commands:=/arm/effort_controller/commands',
              '-r', '/joint_reference:=/arm/joint_reference',
              '-r', '/clock:=/arm_clock', '-r', '~/internals:=/arm/internals',
              '-r', '~/uncertainty:=/arm/uncertainty']
    states, defaults, internals = {}, [], []
    subs = [
        node.create_subscription(JointState, '/arm/joint_states', lambda m: states.setdefault(
            stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec), m), RUN_QOS),
        node.create_subscription(JointState, '/joint_states', defaults.append, QOS),
        node.create_subscription(Float64MultiArray, '/arm/internals',
                                 lambda m: internals.append(list(m.data)), RUN_QOS),
    ]
    try:
        # (a long lockstep timeout: a busy machine must not turn a slow answer, or a slow
        # discovery before the first step, into a miss)
        procs = [spawn(node_argv('plant_node', '-p', 'simulation.mode:=lockstep',
                                 '-p', 'simulation.stop_time:=3.0',
                                 '-p', 'simulation.wait_for_subscribers:=2',
                                 '-p', 'simulation.lockstep_timeout:=30.0', *remaps),
                       ros_env)]
        procs += [spawn(node_argv(module, '-p', 'use_sim_time:=true', *extra, *remaps), ros_env)
                  for module, extra in (
                      ('trajectory_node', ()),
                      # the first step waits until this test's internals subscription is
                      # matched on the publisher's side (seeing the publisher is not enough)
                      ('controller_node', ('-p', 'simulation.mode:=lockstep', '-p',
                                           'simulation.wait_for_internals_subscribers:=1',
                                           # not the module's /cnf_controller (still up)
                                           '-r', '__node:=arm_controller')))]
        activate_controller(node, executor, name='arm_controller')   # as a spawner
        spin_until(executor, lambda: 'stop time 3 s reached' in spawn.read_log(procs[0])
                   or any(p.poll() is not None for p in procs), 90,
                   lambda: spawn.read_log(procs[0])[-1500:] + spawn.read_log(procs[2])[-1500:])
        assert all(p.poll() is None for p in procs)
        # the plant saw every state answered; this process may drop some while it catches up
        assert '3000 periods, 3000 answered, 0 missed' in spawn.read_log(procs[0]), \
            spawn.read_log(procs[0]) + spawn.read_log(procs[2])
        last = 2_999_000_000
        spin_until(executor, lambda: max(states, default=0) == last and internals and stamp_ns(
            internals[-1][0], internals[-1][1]) == last, 20,
            lambda: f'{len(states)} states (newest {max(states, default=None)}), '
                    f'{len(internals)} internals (newest '
                    f'{stamp_ns(*internals[-1][:2]) if internals else None}); internals '
                    f'publishers seen: {subs[2].get_publisher_count()}; controller log:\n'
                    + spawn.read_log(procs[2])[-1500:])
    finally:
        for sub in subs:
            node.destroy_subscription(sub)
    assert defaults == []
    # (this test's subscriptions start before the nodes, so DDS may match them a little
    # late: the first messages can miss them, which is why only the tail is checked)
    assert len(states) > 1500 and len(internals) > 300
    errors = [(row[INTERNALS_INDEX['e1']], row[INTERNALS_INDEX['e2']]) for row in internals]
    # closed loop: q follows q_d = sin t; the error shrinks after the transient
    assert max(max(abs(e1), abs(e2)) for e1, e2 in errors[-300:]) < 0.8
    assert all(math.isfinite(v) for row in internals for v in row)


def test_controller_rejects_bad_inputs_and_picks_joints_by_name(ros, ros_env, spawn):
    """Shuffled names plus an extra joint work; NaN and short states give no command."""
    node, executor = ros
    ns = '/bad_inputs'
    # hand-made messages seconds apart: a watchdog timeout longer than the test
    proc = spawn(node_argv('controller_node', '-p', 'simulation.mode:=realtime',
                           '-p', 'control.controller:=cnf', '-p', 'watchdog.timeout:=60.0',
                           # the law's torque from the first command (the activation
                           # blend is test_lifecycle's subject)
                           '-p', 'watchdog.resume_ramp_time:=0.0',
                           '-r', f'__ns:={ns}'), ros_env)
    activate_controller(node, executor, ns)   # as a spawner: configure, activate
    wait_for_log(spawn, proc, '(realtime)')
    commands = []
    sub = node.create_subscription(Float64MultiArray, f'{ns}/effort_controller/commands',
                                   lambda m: commands.append(list(m.data)), QOS)
    state_pub = node.create_publisher(JointState, f'{ns}/joint_states', QOS)
    reference_pub = node.create_publisher(JointTrajectory, f'{ns}/joint_reference', QOS)
    try:
        spin_until(executor, lambda: state_pub.get_subscription_count() > 0
                   and reference_pub.get_subscription_count() > 0, 30)
        time.sleep(0.5)
        reference_pub.publish(JointTrajectory(joint_names=['joint2', 'joint1'], points=[
            JointTrajectoryPoint(positions=[0.0, 0.0])]))
        stamps = iter(range(1, 1000))

        def state(names, position, velocity):
            msg = JointState(name=names, position=position, velocity=velocity)
            msg.header.stamp.nanosec = next(stamps) * 1_000_000
            state_pub.publish(msg)

        # realtime: a state before the reference gets no command (counted as no_reference);
        # the reference may reach the controller after DDS has matched this publisher, so
        # the first state is sent again, with a newer stamp, until it is answered
        deadline = time.monotonic() + 20
        while not commands:
            assert time.monotonic() < deadline, spawn.read_log(proc)
            state(['gripper', 'joint2', 'joint1'], [9.0, 0.2, 0.1], [0.0, 0.0, 0.0])
            end = time.monotonic() + 0.5
            while not commands and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
        answered = len(commands)
        state(['joint1', 'joint2'], [float('nan'), 0.0], [0.0, 0.0])
        state(['joint1', 'joint2'], [0.0], [0.0, 0.0])
        state(['joint1'], [0.0], [0.0])
        state(['joint2', 'joint1'], [0.2, 0.1], [0.0, 0.0])
        spin_until(executor, lambda: len(commands) == answered + 1, 10)
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(state_pub)
        node.destroy_publisher(reference_pub)
    # the same state, once with an extra joint in another order: the same torque
    assert commands[0] == commands[-1]
    assert all(math.isfinite(v) for v in commands[0])
    spawn.stop(proc)
    proc.wait(timeout=20)
    log = spawn.read_log(proc)
    assert 'non_finite=1' in log and 'length_mismatch=1' in log and 'missing_joint=1' in log


@contextlib.contextmanager
def realtime_plant(ros, ros_env, spawn, ns, command_timeout):
    """Yield (plant process, received states, command publisher) for a realtime plant."""
    node, _ = ros
    proc = spawn(node_argv('plant_node', '-p', 'simulation.mode:=realtime',
                           '-p', f'simulation.command_timeout:={command_timeout!r}',
                           '-r', f'__ns:={ns}'), ros_env)
    states = []
    sub = node.create_subscription(JointState, f'{ns}/joint_states', states.append, QOS)
    command_pub = node.create_publisher(Float64MultiArray, f'{ns}/effort_controller/commands',
                                        QOS)
    try:
        wait_for_log(spawn, proc, 'peers connected')
        yield proc, states, command_pub
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(command_pub)
    spawn.stop(proc)
    proc.wait(timeout=20)


def test_plant_holds_the_last_good_command(ros, ros_env, spawn):
    _, executor = ros

    def applied_after(count):
        return {tuple(s.effort) for s in states[count:]}
    # command_timeout 0: hold the last good command however long no other comes
    plant = realtime_plant(ros, ros_env, spawn, '/bad_commands', 0.0)
    with plant as (proc, states, command_pub):
        command_pub.publish(Float64MultiArray(data=[5.0, -3.0]))
        spin_until(executor, lambda: (5.0, -3.0) in applied_after(0), 30)
        # NaN and a 3-entry command are refused: the plant keeps applying (5, -3)
        command_pub.publish(Float64MultiArray(data=[float('nan'), 1.0]))
        command_pub.publish(Float64MultiArray(data=[1.0, 2.0, 3.0]))
        count = len(states)
        spin_until(executor, lambda: len(states) > count + 50, 30)
        assert applied_after(count) == {(5.0, -3.0)}
        # an absurd command is clamped to the torque limits
        command_pub.publish(Float64MultiArray(data=[1e9, -1e9]))
        spin_until(executor, lambda: (100.0, -50.0) in applied_after(count), 30)
    assert applied_after(0) <= {(0.0, 0.0), (5.0, -3.0), (100.0, -50.0)}
    assert '2 rejected commands' in spawn.read_log(proc)


def test_plant_turns_the_torque_off_when_commands_stop(ros, ros_env, spawn):
    _, executor = ros

    def stamp(s):
        return s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec
    plant = realtime_plant(ros, ros_env, spawn, '/command_timeout', 0.05)
    with plant as (proc, states, command_pub):
        for command in ([5.0, -3.0], [2.0, 1.0]):
            command_pub.publish(Float64MultiArray(data=command))
            spin_until(executor, lambda: any(tuple(s.effort) == tuple(command)
                                             for s in states), 30)
            # no further command: zero effort from 0.05 s (50 periods) after this one
            applied = [i for i, s in enumerate(states) if tuple(s.effort) == tuple(command)]
            spin_until(executor, lambda: len(states) > applied[-1] + 80, 30)
            applied = [i for i, s in enumerate(states) if tuple(s.effort) == tuple(command)]
            held = stamp(states[applied[-1]]) - stamp(states[applied[0]])
            assert 0.04 <= held <= 0.06, held
            assert all(tuple(s.effort) == (0.0, 0.0) for s in states[applied[-1] + 1:])
    log = spawn.read_log(proc)
    assert log.count('applying zero effort until the next one') == 2, log
    assert 'commands again at t =' in log and '2 command timeouts' in log, log


def test_trajectory_publishes_every_point_once_for_each_clock_step(ros, ros_env, spawn):
    """
    Sim time: each /clock step sends the points up to one period past it.

    After a jump of several periods the points already in the past are skipped (the
    controller uses the newest point that applies); the clock going back (a restarted
    plant) starts over.
    """
    node, executor = ros
    ns = '/trajectory_clock'
    proc = spawn(node_argv('trajectory_node', '-p', 'use_sim_time:=true',
                           '-p', 'reference.publish_rate:=1000.0',
                           '-p', 'reference.window_duration:=0.0',   # single points
                           '-p', 'simulation.clock_rate:=1000.0',    # a tick every point
                           '-r', f'__ns:={ns}',
                           '-r', f'/clock:={ns}/clock'), ros_env)
    points = []
    sub = node.create_subscription(
        JointTrajectory, f'{ns}/joint_reference',
        lambda m: points.append(stamp_ns(m.header.stamp.sec, m.header.stamp.nanosec)), QOS)
    clock_pub = node.create_publisher(ClockMsg, f'{ns}/clock', QOS)

    def clock(ms):
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(ms * 1_000_000, 1_000_000_000)
        clock_pub.publish(msg)
    try:
        wait_for_log(spawn, proc, 'reference for')
        spin_until(executor, lambda: sub.get_publisher_count() > 0
                   and clock_pub.get_subscription_count() > 0, 30)
        for ms in (1, 2, 3, 7, 8):   # 3 -> 7 skips three clock steps
            clock(ms)
            spin_until(executor, lambda: points and points[-1] == (ms + 1) * 1_000_000, 30)
        clock(2)                     # the clock went back
        spin_until(executor, lambda: points[-1] == 3_000_000, 30)
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(clock_pub)
    late = [p // 1_000_000 for p in points if p >= 2_000_000]
    # (points 0-1 come with the first clock step or the new-subscriber resend)
    assert late == [2, 3, 4, 7, 8, 9, 2, 3], points
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0, spawn.read_log(proc)


# -- entry points -----------------------------------------------------------------------
#: What a node prints when it logs after its context was shut down (rclpy's SIGINT
#: handler shuts it down before the node's last words), and the rcl location after it.
ROSOUT_NOISE = ('Failed to publish log message to rosout', 'publisher.c')
#: What each node logs on a clean stop (run_node's on_exit ran in a valid context).
LAST_WORDS = {PLANT: 'periods, 0 answered', CONTROLLER: 'shutdown without a model',
              TRAJECTORY: None, RECORDER: 'closed '}


@pytest.mark.parametrize('name', [PLANT, TRAJECTORY, CONTROLLER, RECORDER])
def test_every_node_runs_with_python_m_and_stops_cleanly_on_sigint(
        ros_env, spawn, name, tmp_path):
    if name == RECORDER:
        extra = ['-p', f'output:={tmp_path / "bag"}']
    else:
        extra = ['--params-file', 'config/paper.yaml']
    proc = spawn(node_argv(MODULES[name], *extra, '-r', f'__ns:=/entry_{name}'), ros_env,
                 cwd=REPO_ROOT)
    wait_for_log(spawn, proc, f'{name}]:')
    time.sleep(0.5)   # spinning, not still starting
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0, spawn.read_log(proc)
    log = spawn.read_log(proc)
    assert 'Traceback' not in log
    for noise in ROSOUT_NOISE:
        assert noise not in log, log
    if LAST_WORDS[name]:
        assert LAST_WORDS[name] in log, log


@pytest.mark.parametrize('module', ['plant_node', 'controller_node'])
def test_thread_priority_gives_the_node_sched_fifo_or_a_warning(ros_env, spawn, module):
    proc = spawn(node_argv(module, '-p', 'thread_priority:=5',
                           '-r', f'__ns:=/priority_{module}'), ros_env, cwd=REPO_ROOT)
    # the last line of each node's start: the priority was set (or refused) before it
    wait_for_log(spawn, proc, {'plant_node': 'waiting for',
                               'controller_node': 'waiting for configure'}[module])
    log = spawn.read_log(proc)
    if 'threads run with SCHED_FIFO priority 5' in log:
        threads = os.listdir(f'/proc/{proc.pid}/task')
        assert threads and all(os.sched_getscheduler(int(tid)) == os.SCHED_FIFO
                               for tid in threads)
        assert os.sched_getparam(proc.pid).sched_priority == 5
    else:   # not permitted here: a warning, and the node runs on
        assert 'thread_priority 5 not applied' in log, log
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER
    spawn.stop(proc)
    assert proc.wait(timeout=20) == 0, spawn.read_log(proc)


def test_bringup_help_runs_with_python_m(ros_env):
    proc = subprocess.run([sys.executable, '-m', 'cnf_fuzzy_ros.apps.bringup', '--help'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and '--controller' in proc.stdout and '--mode' in proc.stdout


def test_the_parameter_table_of_the_docs_is_generated_from_the_schema():
    with open(os.path.join(REPO_ROOT, 'docs', 'ros_interface.md'), encoding='utf-8') as stream:
        text = stream.read()
    assert parameters_markdown() in text, \
        'regenerate: python -m cnf_fuzzy_ros.ros.parameters --doc docs/ros_interface.md'
