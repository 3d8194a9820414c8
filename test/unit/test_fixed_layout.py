"""wire.cdr_layout.FixedLayout: a message rewritten in place is the message serialized anew."""

import struct

from builtin_interfaces.msg import Time
from cnf_fuzzy_ros.bags.writer import TYPESTORE
from cnf_fuzzy_ros.wire import topic_contract
from cnf_fuzzy_ros.wire.cdr_layout import FixedLayout, internals_stamp_offset
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

TS = get_typestore(TYPESTORE)
UR5E = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
        'wrist_2_joint', 'wrist_3_joint']


def _joint_state_cdr(names, sec, nanosec, position, velocity, effort):
    """Serialize a JointState with rosbags (the oracle: its own CDR serializer)."""
    types = TS.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec), frame_id='')
    return TS.serialize_cdr(types['sensor_msgs/msg/JointState'](
        header=header, name=names, position=np.asarray(position, float),
        velocity=np.asarray(velocity, float), effort=np.asarray(effort, float)),
        'sensor_msgs/msg/JointState')


@pytest.mark.parametrize('names', [['joint1', 'joint2'], UR5E, ['a']])
def test_joint_state_bytes_equal_a_fresh_serialization_and_rclpy_reads_them(names):
    n = len(names)
    layout = FixedLayout.joint_state(names)
    rng = np.random.default_rng(n)
    for sec, nanosec in ((0, 0), (7, 999_999_999), (2 ** 31 - 1, 1)):
        q, w, tau = (rng.normal(size=n) * 10.0 ** rng.integers(-3, 4) for _ in range(3))
        raw = layout.pack(sec, nanosec, q, w, tuple(tau))
        assert raw == _joint_state_cdr(names, sec, nanosec, q, w, tau)
        back = deserialize_message(raw, JointState)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (sec, nanosec)
        assert list(back.name) == names
        assert np.array_equal(back.position, q) and np.array_equal(back.velocity, w)
        assert np.array_equal(back.effort, tau)


def test_effort_only_joint_state_and_clock_bytes_equal_a_fresh_serialization():
    names = ['joint1', 'joint2']
    layout = FixedLayout.joint_state(names, position=False, velocity=False)
    raw = layout.pack(3, 4000, (), (), (-1.5, 2.25e-9))
    assert raw == _joint_state_cdr(names, 3, 4000, [], [], [-1.5, 2.25e-9])
    back = deserialize_message(raw, JointState)
    assert list(back.effort) == [-1.5, 2.25e-9] and len(back.position) == 0
    clock = FixedLayout.clock()
    # rclpy serializes a Clock to exactly these 12 bytes
    assert clock.pack(12, 345) == serialize_message(Clock(clock=Time(sec=12, nanosec=345)))
    # the layout is reused: a second pack keeps nothing of the first
    assert clock.pack(0, 1) == serialize_message(Clock(clock=Time(sec=0, nanosec=1)))


def test_a_message_that_is_not_little_endian_cdr_is_refused():
    with pytest.raises(ValueError):
        FixedLayout(b'\x00\x00\x00\x00' + bytes(8))


@pytest.mark.parametrize('n_joints', [2, 6])
def test_internals_stamp_offset_reads_the_state_stamp(n_joints):
    width = len(topic_contract.internals_fields(n_joints))
    data = np.arange(width, dtype=float) + 0.5
    data[:2] = (17.0, 250_000_000.0)
    message = Float64MultiArray(data=data.tolist())
    message.layout.dim = [MultiArrayDimension(label=topic_contract.internals_label(n_joints),
                                              size=width, stride=width)]
    raw = serialize_message(message)
    offset = internals_stamp_offset(raw)
    assert struct.unpack_from('<2d', raw, offset) == (17.0, 250_000_000.0)
    assert np.array_equal(np.frombuffer(raw, '<f8', width, offset), data)
