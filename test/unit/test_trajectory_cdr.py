"""wire.trajectory_cdr against rclpy's own serialization of JointTrajectory messages."""

from builtin_interfaces.msg import Duration, Time
from cnf_fuzzy_ros.model.robot_model import make_config
from cnf_fuzzy_ros.safety.guarded_controller import GuardedController
from cnf_fuzzy_ros.safety.input_validation import checked_points
from cnf_fuzzy_ros.wire.trajectory_cdr import CdrError, decode_joint_trajectory
from cnf_fuzzy_ros.wire.trajectory_cdr import WindowReader
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def message(rng, names, points, fields=('positions', 'velocities', 'accelerations'),
            frame_id=''):
    """Return a JointTrajectory of random values, stamped at a random time."""
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp = Time(sec=int(rng.integers(0, 2**31)), nanosec=int(rng.integers(0, 10**9)))
    msg.header.frame_id = frame_id
    for i in range(points):
        point = JointTrajectoryPoint(time_from_start=Duration(sec=i // 3, nanosec=i * 1000))
        for field in fields:
            setattr(point, field, rng.normal(size=len(names)).tolist())
        msg.points.append(point)
    return msg


def expected_points(msg):
    """Oracle: the points read from the rclpy message's own fields."""
    start = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    return [(start + p.time_from_start.sec * 10**9 + p.time_from_start.nanosec,
             tuple(p.positions), tuple(p.velocities), tuple(p.accelerations))
            for p in msg.points]


@pytest.mark.parametrize('names, frame_id, fields', [
    (['joint1', 'joint2'], '', ('positions', 'velocities', 'accelerations')),
    (['a', 'shoulder_lift_joint', 'x' * 7], 'base', ('positions', 'velocities')),
    (['j'], 'odd length', ('positions', 'accelerations', 'effort')),
    (['j1', 'j2', 'j3', 'j4', 'j5', 'j6'], 'w', ('positions',)),
])
def test_decoding_and_the_array_reader_agree_with_the_message_fields(names, frame_id, fields):
    rng = np.random.default_rng(len(names))
    reader = WindowReader()
    for count, points in enumerate((20, 40, 40, 60)):
        msg = message(rng, names, points, fields, frame_id)
        raw = serialize_message(msg)
        stamp, got_names, got = decode_joint_trajectory(raw)
        assert got_names == names and got == expected_points(msg)
        layout = reader.layout
        window = reader.read(raw)
        assert window.names == names and window.positions is not None
        if count == 2:   # the layout of the message before: read at its offsets
            assert layout is not None and reader.layout is layout
        assert [(t, tuple(q), tuple(v), tuple(a)) for t, q, v, a in window.points()] == got


@pytest.mark.parametrize('points', [1, 3])
def test_a_short_message_is_decoded_point_by_point(points):
    msg = message(np.random.default_rng(points), ['joint1', 'joint2'], points)
    window = WindowReader().read(serialize_message(msg))
    assert window.positions is None and window.points() == expected_points(msg)


def test_points_of_different_lengths_in_one_message_are_kept_as_decoded():
    rng = np.random.default_rng(1)
    msg = message(rng, ['joint1', 'joint2'], 30)
    msg.points[2].velocities = []
    window = WindowReader().read(serialize_message(msg))
    assert window.positions is None and window.points() == expected_points(msg)


def test_other_bytes_are_a_cdr_error():
    raw = serialize_message(message(np.random.default_rng(2), ['joint1'], 3))
    with pytest.raises(CdrError):
        decode_joint_trajectory(b'\x00\x00\x00\x00' + raw[4:])    # big endian
    with pytest.raises(CdrError):
        decode_joint_trajectory(raw[:len(raw) // 2])


def test_checked_points_equal_the_point_by_point_checks_or_defer_to_them():
    cfg = make_config({'simulation.mode': 'lockstep', 'control.controller': 'cnf_af2'})
    core = GuardedController(cfg, lambda level, text, throttle=None: None)
    rng = np.random.default_rng(3)
    reader = WindowReader()
    for _ in range(2):
        msg = message(rng, ['joint2', 'extra', 'joint1'], 20, ('positions', 'velocities'))
        window = reader.read(serialize_message(msg))
        times, samples = checked_points(core.reference_input, window)
        oracle = [(t, core.reference_input.select(msg.joint_names, q, v, a))
                  for t, q, v, a in expected_points(msg)]
        assert list(zip(times, samples)) == oracle
    msg.points[7].positions[2] = float('nan')                 # a bad value
    assert checked_points(core.reference_input, reader.read(serialize_message(msg))) is None
    msg.points[7].positions[2] = 0.0
    msg.joint_names = ['joint2', 'extra', 'joint9']           # a missing joint
    assert checked_points(core.reference_input, reader.read(serialize_message(msg))) is None
