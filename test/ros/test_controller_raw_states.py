"""
cnf_controller takes /joint_states serialized: the same commands as the deserialized path.

The node's own callbacks are called with serialized messages (no DDS traffic: the node
is built in this process and not spun); the oracle is the node's former path, a
GuardedController fed with the fields of rclpy's deserialize_message.  The states come
in the driver's order with an extra joint, with NaN on the extra joint (accepted) and
on a controlled one (refused), a repeated stamp, big-endian CDR (rclpy's fallback),
and bytes that no deserializer reads (refused as 'malformed', never an exception).
"""

import math
import os
import random
import struct

from cnf_fuzzy_ros.ros.controller_node import ControllerNode
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController
from cnf_fuzzy_ros.wire.topic_contract import JOINT_REFERENCE, JOINT_STATES
import pytest
import rclpy
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

pytestmark = pytest.mark.ros

UR5E = os.path.join(os.path.dirname(__file__), '..', '..', 'config', 'robots', 'ur5e.urdf')
ARMS = {
    'paper': ({}, ['joint2', 'gripper_joint', 'joint1']),
    'ur5e': ({'model.source': 'urdf', 'model.urdf': UR5E},
             ['wrist_3_joint', 'gripper_joint', 'elbow_joint', 'shoulder_pan_joint',
              'wrist_1_joint', 'shoulder_lift_joint', 'wrist_2_joint']),
}
MS = 1_000_000


def big_endian_joint_state(msg):
    """Serialize ``msg`` as CDR_BE by hand (rclpy's deserializer reads it; the reader not)."""
    body = bytearray(struct.pack('>iI', msg.header.stamp.sec, msg.header.stamp.nanosec))

    def u32(value):
        body.extend(bytes(-len(body) % 4) + struct.pack('>I', value))

    def string(text):
        data = text.encode() + b'\x00'
        u32(len(data))
        body.extend(data)
    string(msg.header.frame_id)
    u32(len(msg.name))
    for name in msg.name:
        string(name)
    for values in (msg.position, msg.velocity, msg.effort):
        u32(len(values))
        if len(values):
            body.extend(bytes(-len(body) % 8) + struct.pack(f'>{len(values)}d', *values))
    return b'\x00\x00\x00\x00' + bytes(body)


@pytest.fixture
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


@pytest.mark.parametrize('arm', sorted(ARMS))
def test_serialized_states_give_the_commands_of_the_deserialized_path(context, arm):
    overrides, broadcast = ARMS[arm]
    overrides = {'simulation.mode': 'lockstep', 'control.controller': 'cnf_af2',
                 'watchdog.timeout': 1000.0, **overrides}   # no engagement on a slow run
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])
    try:
        # no DDS here (the callbacks are called directly): the transitions a spawner's
        # change_state requests run, in this process
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        commands = []
        node.publish_command = commands.append
        node.command_matched = True
        oracle = GuardedController(node.session.cfg, lambda level, text, throttle=None: None)
        oracle.activate()
        expected = []
        joints = list(node.session.core.joints)
        rng = random.Random(len(joints))
        malformed = 0
        for k in range(200):
            reference = JointTrajectory(joint_names=joints, points=[JointTrajectoryPoint(
                positions=[0.5 * math.sin(0.01 * k + i) for i in range(len(joints))])])
            reference.header.stamp.sec, reference.header.stamp.nanosec = divmod(k * MS, 10**9)
            raw_reference = serialize_message(reference)
            node.on_reference(raw_reference)
            msg = deserialize_message(raw_reference, JointTrajectory)
            oracle.take_reference(msg.joint_names, [(k * MS, p.positions, p.velocities,
                                                     p.accelerations) for p in msg.points], 0.0)
            state = JointState(name=broadcast, position=[rng.uniform(-1, 1) for _ in broadcast],
                               velocity=[rng.uniform(-2, 2) for _ in broadcast],
                               effort=[math.nan] * len(broadcast))
            state.header.stamp.sec, state.header.stamp.nanosec = divmod(
                (k - 1 if k % 37 == 5 else k) * MS, 10**9)          # now and then a repeat
            state.velocity[1] = math.nan                            # the gripper's: ignored
            if k % 23 == 11:
                state.velocity[0] = math.nan                        # a controlled joint's
            raw = serialize_message(state)
            if k % 19 == 7:
                raw = big_endian_joint_state(state)                 # rclpy's fallback
            if k % 29 == 13:                                        # nobody can read these
                raw = (raw[:40], b'\x00\x01', raw[:12] + b'\xff\xff\xff\x7f' + raw[16:])[k % 3]
                malformed += 1
                node.on_joint_state(raw)
                continue
            node.on_joint_state(raw)
            msg = deserialize_message(raw, JointState)   # the former path
            oracle.take_state((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.name,
                              msg.position, msg.velocity, 0.0)
            result = oracle.step(0.0)
            if result is not None:
                expected.append(result[0])
        assert commands == expected and len(expected) > 150
        rejected = dict(node.session.core.rejections)
        assert rejected.pop((JOINT_STATES, 'malformed')) == malformed > 0
        assert rejected == dict(oracle.rejections)
        assert rejected[(JOINT_STATES, 'non_finite')] > 0
        assert rejected[(JOINT_STATES, 'duplicate')] > 0
        assert all(math.isfinite(c) for command in commands for c in command)
        # a reference that no deserializer reads is refused too
        node.on_reference(b'\x00\x01\x00\x00' + b'\x07' * 9)
        node.on_reference(b'\x00\x00\x00\x00' + b'\x07' * 9)
        assert node.session.core.rejections[(JOINT_REFERENCE, 'malformed')] == 2
    finally:
        node.destroy_node()
