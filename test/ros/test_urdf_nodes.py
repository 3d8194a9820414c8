"""
plant_sim and trajectory_generator on an arm from its URDF, taken from /robot_description.

Both nodes start with ``model.source: urdf`` and no URDF (the plant with the shipped
config/robot_template.yaml), wait for the topic
(transient local, published here after they started), and then run the URDF's joints:
the plant publishes their states, applies n-entry commands clamped to the URDF's effort
limits and refuses other lengths; the trajectory generator streams n-joint references
inside the joint limits.  A runtime URDF with other joints is refused.  A bad URDF on
the topic stops each node with one line and exit status 2.
"""

import math
import os
import sys
import time

from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.params.parameter_files import SOURCE_ROOT
from cnf_fuzzy_ros.ros.transport import ROBOT_DESCRIPTION_QOS
import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
import ros_isolation
from ros_isolation import in_process_node, wait_for_log
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import JointTrajectory

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ROBOTS = os.path.join(SOURCE_ROOT, 'config', 'robots')
UR5E = os.path.join(ROBOTS, 'ur5e.urdf')
TEMPLATE = os.path.join(SOURCE_ROOT, 'config', 'robot_template.yaml')
START_TIMEOUT_S = 30.0


def node_argv(module, *ros_args):
    return [sys.executable, '-m', f'cnf_fuzzy_ros.ros.{module}', '--ros-args', *ros_args]


def read(path):
    with open(path, encoding='utf-8') as stream:
        return stream.read()


@pytest.fixture(scope='module')
def ros():
    yield from in_process_node('test_urdf_nodes')


def spin_until(executor, condition, timeout=START_TIMEOUT_S, explain=str):
    ros_isolation.spin_until(executor, condition, timeout, explain)


def set_parameter(executor, client, name, value, timeout=30.0):
    """Return the result of one set_parameters call, sent again if not answered in 5 s."""
    deadline = time.monotonic() + timeout
    while True:
        future = client.set_parameters([Parameter(name, value=value)])
        resend_at = min(deadline, time.monotonic() + 5.0)
        while not future.done() and time.monotonic() < resend_at:
            executor.spin_once(timeout_sec=0.05)
        if future.done():
            return future.result().results[0]
        assert time.monotonic() < deadline, 'no answer to set_parameters'


def test_plant_and_trajectory_take_the_urdf_from_the_topic_and_run_its_joints(
        ros, ros_env, spawn):
    node, executor = ros
    ns = '/urdf_nodes'
    cfg = make_config({'model.source': 'urdf', 'model.urdf': UR5E})
    joints, limits = list(cfg.joints), list(cfg['control.torque_limit'])
    # (no controller: the commands below spin the light wrist joints up fast, so the
    # divergence bounds are out of the way)
    # the shipped template (model.source urdf, no URDF, joints []) plus a few values
    plant = spawn(node_argv('plant_node', '--params-file', TEMPLATE,
                            '-p', 'simulation.mode:=realtime',
                            '-p', 'simulation.command_timeout:=0.0',
                            '-p', 'simulation.divergence_velocity:=1.0e9',
                            '-p', 'simulation.divergence_position:=1.0e9', '-r', f'__ns:={ns}'),
                  ros_env)
    trajectory = spawn(node_argv('trajectory_node', '-p', 'model.source:=urdf',
                                 '-r', f'__ns:={ns}'), ros_env)
    for proc in (plant, trajectory):
        wait_for_log(spawn, proc, f'waiting for {ns}/robot_description')
    states, references, applied_efforts = [], [], set()

    def on_state(msg):
        states.append(msg)
        applied_efforts.add(tuple(msg.effort))
    subs = [node.create_subscription(JointState, f'{ns}/joint_states', on_state, QOS),
            node.create_subscription(JointTrajectory, f'{ns}/joint_reference',
                                     references.append, QOS)]
    commands = node.create_publisher(Float64MultiArray, f'{ns}/effort_controller/commands',
                                     QOS)
    # published after both nodes started: transient local brings it to them
    description = node.create_publisher(String, f'{ns}/robot_description',
                                        ROBOT_DESCRIPTION_QOS)
    description.publish(String(data=read(UR5E)))
    try:
        wait_for_log(spawn, plant, 'peers connected')
        wait_for_log(spawn, trajectory, f'sine reference for {joints}')
        assert f'joints {joints}' in spawn.read_log(plant)

        def applied(effort):
            return lambda: tuple(effort) in applied_efforts
        command = [10.0, -20.0, 30.0, -0.5, 0.5, -0.5]
        commands.publish(Float64MultiArray(data=command))
        spin_until(executor, applied(command))
        # the URDF's effort limits clamp (150 and 28 N*m)
        commands.publish(Float64MultiArray(data=[1e9, -1e9] * 3))
        spin_until(executor, applied([limits[0], -limits[1], limits[2], -limits[3],
                                      limits[4], -limits[5]]))
        commands.publish(Float64MultiArray(data=[0.0] * 6))
        spin_until(executor, applied([0.0] * 6))
        # a command of the paper arm's size is refused
        commands.publish(Float64MultiArray(data=[1.0, 2.0]))
        spin_until(executor, lambda: len(references) > 10)
    finally:
        # (1 kHz on both would starve the parameter client's responses in this executor)
        for sub in subs:
            node.destroy_subscription(sub)
        node.destroy_publisher(commands)
    try:
        client = AsyncParameterClient(node, f'{ns}/plant_sim')
        assert client.wait_for_services(timeout_sec=START_TIMEOUT_S)
        other = set_parameter(executor, client, 'robot_description',
                              read(os.path.join(ROBOTS, 'paper_arm.urdf')))
        assert not other.successful and 'stay' in other.reason, other.reason
        same = set_parameter(executor, client, 'robot_description', read(UR5E) + '\n')
        assert same.successful, same.reason
    finally:
        node.destroy_publisher(description)
    assert {tuple(s.name) for s in states} == {tuple(joints)}
    assert all(len(s.position) == len(s.velocity) == len(s.effort) == 6 for s in states)
    assert all(math.isfinite(v) for s in states for v in s.position)
    lower, upper = cfg.arm.lower, cfg.arm.upper
    for msg in references:   # (a window of points, or one point: every point is checked)
        assert list(msg.joint_names) == joints and msg.points
        for point in msg.points:
            assert len(point.positions) == len(point.velocities) == 6
            assert all(lo <= q <= hi for q, lo, hi in zip(point.positions, lower, upper))
    for proc in (plant, trajectory):
        spawn.stop(proc)
        assert proc.wait(timeout=20) == 0, spawn.read_log(proc)
    log = spawn.read_log(plant)
    assert 'need 6 finite entries' in log and '1 rejected commands' in log, log
    assert 'Traceback' not in log + spawn.read_log(trajectory)


#: node module -> its node name
NODES = {'plant_node': 'plant_sim', 'trajectory_node': 'trajectory_generator'}


def test_a_bad_urdf_on_the_topic_is_one_line_and_exit_2(ros, ros_env, spawn):
    """Each node in its own namespace; both start at once (start-up is most of it)."""
    node, executor = ros
    procs, descriptions = {}, []
    for module, name in NODES.items():
        procs[module] = spawn(node_argv(module, '-p', 'model.source:=urdf',
                                        '-r', f'__ns:=/bad_urdf_{name}'), ros_env)
    try:
        for module, name in NODES.items():
            wait_for_log(spawn, procs[module], 'waiting for')
            description = node.create_publisher(String, f'/bad_urdf_{name}/robot_description',
                                                ROBOT_DESCRIPTION_QOS)
            descriptions.append(description)
            description.publish(String(data='<robot name="broken"><link name="a"></robot>'))
        spin_until(executor, lambda: all(p.poll() is not None for p in procs.values()))
    finally:
        for description in descriptions:
            node.destroy_publisher(description)
    for module, proc in procs.items():
        log = spawn.read_log(proc)
        assert proc.returncode == 2, (module, log)
        lines = [line for line in log.splitlines() if 'refusing to start' in line]
        assert len(lines) == 1 and "'robot_description'" in lines[0], (module, log)
        assert 'not well-formed XML' in lines[0] and 'Traceback' not in log, (module, log)


def _dds_receive_threads():
    """Return the names of this process's DDS receive threads (each names its port)."""
    tasks = os.listdir('/proc/self/task')
    names = []
    for task in tasks:
        try:
            with open(f'/proc/self/task/{task}/comm', encoding='utf-8') as stream:
                names.append(stream.read().strip())
        except OSError:    # a thread that ended meanwhile
            pass
    return sorted(name for name in names if name.startswith('dds.udp.'))


def test_one_participant_serves_the_probe_the_listener_and_the_node(
        ros_env, spawn, monkeypatch):
    """
    Waiting for /robot_description costs no DDS participant of its own.

    rmw_fastrtps ends a context's participant with its last node: the probe and the
    listener, each alone in the context, would each have had one, torn down before the
    node's.  The participant's receive threads are named after its ports, so the same
    threads while the listener waits and when the node is built mean one participant.
    """
    import rclpy
    from cnf_fuzzy_ros.ros import robot_description
    ns = '/one_participant'
    publisher = spawn([sys.executable, '-m', 'cnf_fuzzy_ros.ros.robot_description', UR5E,
                       '--ros-args', '-r', f'__ns:={ns}'], ros_env)
    wait_for_log(spawn, publisher, 'characters')
    seen = {}
    wait = robot_description.wait_for_description

    def spied_wait(node_name, context=None, timeout=None):
        seen['waiting'] = _dds_receive_threads()
        return wait(node_name, context, timeout)
    monkeypatch.setattr(robot_description, 'wait_for_description', spied_wait)
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '-p', 'model.source:=urdf',
                                      '-r', f'__ns:={ns}'])

    class Built:
        def __init__(self, parameter_overrides=()):
            seen['building'] = _dds_receive_threads()
            self.overrides = parameter_overrides
            self.node = rclpy.create_node('trajectory_generator', context=context,
                                          start_parameter_services=False)
    try:
        built = robot_description.node_with_model(Built, 'trajectory_generator', context)
        assert [p.value for p in built.overrides] == [read(UR5E)]
        assert seen['waiting'] and seen['waiting'] == seen['building'], seen
        # the anchor is gone once the node is built
        names = [name for name, _ in built.node.get_node_names_and_namespaces()]
        assert not [name for name in names if name.startswith('_cnf_fuzzy_startup')], names
        built.node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
