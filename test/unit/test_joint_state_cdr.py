"""
wire.joint_state_cdr against rclpy's own (de)serialization of sensor_msgs/JointState.

The oracle is rclpy: serialize_message writes the random messages, deserialize_message
reads them back; the reader must give the same stamp, names and arrays (bit for bit,
NaN included).  Exact-length bytes come from rosbags' serializer (rclpy's buffers carry
trailing bytes), so that every truncation is known to be short.
"""

from array import array
import math
import random
import struct

from cnf_fuzzy_ros.bags.writer import TYPESTORE
from cnf_fuzzy_ros.safety.input_validation import JointStateInput, RejectedInput
from cnf_fuzzy_ros.wire.cdr_layout import FixedLayout
from cnf_fuzzy_ros.wire.joint_state_cdr import CdrEncodingError, CdrError, JointStateReader
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore
from sensor_msgs.msg import JointState

TS = get_typestore(TYPESTORE)
SPECIAL = [math.nan, math.inf, -math.inf, -0.0, 5e-324, 1.7976931348623157e308]
JOINTS = ['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
          'wrist_2_joint', 'wrist_3_joint']


def random_name(rng):
    """Return a joint name of 1-24 characters, sometimes not ASCII."""
    letters = 'abcdefghijklmnopqrstuvwxyz_0123456789' + ('äß→' if rng.random() < 0.2 else '')
    return ''.join(rng.choice(letters) for _ in range(rng.randint(1, 24)))


def random_values(rng, count):
    """Return ``count`` floats: normal ones of any scale, and now and then NaN or inf."""
    return [rng.choice(SPECIAL) if rng.random() < 0.1 else
            rng.gauss(0.0, 1.0) * 10.0 ** rng.randint(-6, 6) for _ in range(count)]


def random_state(rng, names=None):
    """Return a JointState of random names (any order), frame_id, lengths and values."""
    if names is None:
        names = list(dict.fromkeys(random_name(rng) for _ in range(rng.randint(0, 9))))
    msg = JointState(name=names)
    msg.header.stamp.sec = rng.randint(-2 ** 31, 2 ** 31 - 1)
    msg.header.stamp.nanosec = rng.randint(0, 2 ** 32 - 1)
    msg.header.frame_id = 'f' * rng.choice([0, 1, 2, 3, 4, 5, 7, 8, 31, 100])
    for field in ('position', 'velocity', 'effort'):
        # as long as the names, empty, or (a bad driver) another length
        count = rng.choice([len(names)] * 3 + [0, rng.randint(0, 12)])
        setattr(msg, field, random_values(rng, count))
    return msg


def assert_fields_equal(fields, msg):
    """Assert that the reader's fields are the message's, bit for bit, of the same types."""
    assert (fields.sec, fields.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec)
    assert type(fields.names) is list and fields.names == list(msg.name)
    for got, expected in zip((fields.position, fields.velocity, fields.effort),
                             (msg.position, msg.velocity, msg.effort)):
        assert type(got) is array and got.typecode == 'd'
        assert got.tobytes() == array('d', expected).tobytes()   # NaN bits too


def exact_bytes(msg):
    """Serialize ``msg`` with rosbags: exactly the bytes the fields need, none after."""
    types = TS.types
    header = types['std_msgs/msg/Header'](stamp=types['builtin_interfaces/msg/Time'](
        sec=msg.header.stamp.sec, nanosec=msg.header.stamp.nanosec),
        frame_id=msg.header.frame_id)
    return bytes(TS.serialize_cdr(types['sensor_msgs/msg/JointState'](
        header=header, name=list(msg.name),
        position=np.array(msg.position, float), velocity=np.array(msg.velocity, float),
        effort=np.array(msg.effort, float)), 'sensor_msgs/msg/JointState'))


def test_random_joint_states_read_as_rclpy_deserializes_them():
    rng = random.Random(11)
    reader = JointStateReader()
    previous = None
    for _ in range(400):
        msg = random_state(rng)
        if previous is not None and rng.random() < 0.5:   # a layout again, new values
            msg = random_state(rng, list(previous.name))
            msg.header.frame_id = previous.header.frame_id
        raw = serialize_message(msg)
        assert_fields_equal(reader.read(raw), deserialize_message(raw, JointState))
        assert_fields_equal(reader.read(exact_bytes(msg)), msg)
        previous = msg


def test_one_layout_is_decoded_once_and_its_later_messages_read_at_the_offsets():
    # the plant's own bytes (wire.cdr_layout.FixedLayout), two layouts taking turns
    layouts = {2: FixedLayout.joint_state(['joint1', 'joint2']),
               7: FixedLayout.joint_state(JOINTS + ['gripper_joint'])}
    reader = JointStateReader()
    rng = np.random.default_rng(5)
    for _ in range(3):
        for n, layout in layouts.items():
            for k in range(50):
                raw = layout.pack(k, 1000 * k, *(rng.normal(size=n) for _ in range(3)))
                assert_fields_equal(reader.read(raw), deserialize_message(raw, JointState))
    assert reader.decoded == 6   # at each switch of layout, never within one


def test_a_message_that_differs_from_the_kept_layout_only_in_a_count_is_decoded():
    names = JOINTS + ['gripper_joint']
    reader = JointStateReader()
    rng = random.Random(4)
    base = {'position': 7, 'velocity': 7, 'effort': 7}
    variants = [base, base, {**base, 'velocity': 0}, {**base, 'velocity': 0},
                {**base, 'effort': 9}, {**base, 'position': 6}, base, {**base, 'effort': 0}]
    for lengths in variants:
        msg = JointState(name=names, **{f: random_values(rng, n) for f, n in lengths.items()})
        for raw in (serialize_message(msg), exact_bytes(msg)):
            assert_fields_equal(reader.read(raw), deserialize_message(raw, JointState))
    assert reader.decoded <= 12   # of 16 reads: a repeated layout is read at its offsets


def test_names_with_nul_bytes_and_bad_utf8_read_as_rclpy_reads_them():
    def joint_state(name_bytes, frame_id=b''):
        body = bytearray(struct.pack('<iIi', 1, 2, len(frame_id)) + frame_id)
        body += bytes(-len(body) % 4) + struct.pack('<I', len(name_bytes))
        for data in name_bytes:
            body += bytes(-len(body) % 4) + struct.pack('<I', len(data)) + data
        body += bytes(-len(body) % 4) + struct.pack('<III', 0, 0, 0)
        return b'\x00\x01\x00\x00' + bytes(body)
    cases = [[b'ab\x00'], [b'ab'], [b''], [b'\xff\xfe\x00'], [b'a\x00b\x00'],
             [b'x\x00', b'\xc3\xa4\x00', b'yz']]
    for names in cases:
        raw = joint_state(names, frame_id=b'odd')
        assert_fields_equal(JointStateReader().read(raw), deserialize_message(raw, JointState))


def test_every_truncation_is_a_cdr_error_naming_it_on_both_paths():
    rng = random.Random(3)
    for _ in range(12):
        msg = random_state(rng)
        raw = exact_bytes(msg)
        warm = JointStateReader()
        warm.read(raw)                  # holds this very layout: the offsets path
        for cut in range(len(raw)):
            for reader in (JointStateReader(), warm):
                with pytest.raises(CdrError) as error:
                    reader.read(raw[:cut])
                assert error.type is CdrError   # not CdrEncodingError
                assert ('truncated or malformed JointState' if cut >= 4 else
                        'encapsulation header') in str(error.value)
        assert_fields_equal(warm.read(raw), msg)


def test_counts_beyond_the_end_and_random_corruption_never_raise_anything_else():
    msg = JointState(name=JOINTS, position=[0.1] * 6, velocity=[0.2] * 6, effort=[0.3] * 6)
    raw = bytes(exact_bytes(msg))
    effort_count_at = len(raw) - 48 - 8   # 6 doubles, after the count and 4 bytes padding
    assert struct.unpack_from('<I', raw, effort_count_at)[0] == 6
    # frame_id length, name count, first name length, effort count: each made huge
    for offset, words in ((12, 'string'), (20, 'strings cannot fit'), (24, 'string'),
                          (effort_count_at, 'float64')):
        bad = bytearray(raw)
        struct.pack_into('<I', bad, offset, 0xFFFFFFF0)
        with pytest.raises(CdrError, match=words):
            JointStateReader().read(bytes(bad))
    rng = random.Random(8)
    reader = JointStateReader()
    for _ in range(3000):
        bad = bytearray(raw)
        for _ in range(rng.randint(1, 4)):
            bad[rng.randrange(len(bad))] = rng.randrange(256)
        try:
            fields = reader.read(bytes(bad))
        except CdrError:
            continue
        # read: every array fits in the bytes it came from
        assert 8 * sum(map(len, fields[3:])) <= len(bad)


def test_another_encoding_is_refused_for_the_caller_to_deserialize():
    raw = serialize_message(JointState(name=['a'], position=[1.0], velocity=[2.0]))
    for header in (b'\x00\x00\x00\x00', b'\x00\x07\x00\x00', b'\x01\x01\x00\x00'):
        with pytest.raises(CdrEncodingError):
            JointStateReader().read(header + raw[4:])
    for short in (b'', b'\x00', b'\x00\x01', b'\x00\x01\x00'):
        with pytest.raises(CdrError):
            JointStateReader().read(short)


def test_the_fields_feed_the_checks_which_refuse_nan_and_inf_of_the_configured_joints():
    rng = random.Random(21)
    reader = JointStateReader()
    reasons = []
    for k in range(300):
        names = JOINTS + [random_name(rng) + '_extra' for _ in range(rng.randint(0, 2))]
        rng.shuffle(names)
        fields = {f: [rng.uniform(-3.0, 3.0) for _ in names] for f in
                  ('position', 'velocity', 'effort')}
        if rng.random() < 0.5:   # one special value somewhere, a joint of ours or not
            fields[rng.choice(list(fields))][rng.randrange(len(names))] = rng.choice(
                SPECIAL[:3] + [2.0e4])
        if rng.random() < 0.1:   # a driver that sends no velocity
            fields['velocity'] = []
        msg = JointState(name=names, **fields)
        msg.header.stamp.sec = k
        state = reader.read(serialize_message(msg))
        # the oracle: the rules applied by name to the message's own fields
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            reason = 'length_mismatch'
        else:
            picked = [v for field in (msg.position, msg.velocity)
                      for name, v in zip(names, field) if name in JOINTS]
            reason = ('non_finite' if not all(map(math.isfinite, picked)) else
                      'implausible' if max(map(abs, picked)) > 1.0e4 else None)
        checker = JointStateInput(JOINTS, plausible_limit=1.0e4)
        try:
            q, qdot = checker.select(k, state.names, state.position, state.velocity)
        except RejectedInput as error:
            assert error.reason == reason
        else:
            assert reason is None
            table = dict(zip(names, zip(msg.position, msg.velocity)))
            assert q == tuple(table[j][0] for j in JOINTS)
            assert qdot == tuple(table[j][1] for j in JOINTS)
        reasons.append(reason)
    assert {reasons.count(r) > 10 for r in
            (None, 'non_finite', 'implausible', 'length_mismatch')} == {True}
