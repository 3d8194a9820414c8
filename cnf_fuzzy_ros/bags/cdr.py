"""
Decoding the CDR messages of a bag into numpy arrays, fast (ROS-free); fixed-layout encoding.

Messages of one publisher share their layout (length, joint names, array label), so one
message per layout is parsed, its field offsets are checked against rosbags'
deserializer, and the numbers of all messages whose other bytes are the same are taken
as arrays at once.  A message that differs is deserialized on its own.  Joint states
are mapped by joint name (core.joint_order.JointOrder) into the configured joint order.

The same offsets serve the other way (:class:`FixedLayout`): a publisher whose messages
keep one layout (plant_sim's joint states, F and /clock) serializes one message, then
rewrites only its stamp and numbers in place and publishes the bytes, at a third of the
cost of converting a Python message each period.  :func:`internals_stamp_offset` finds
where an internals row's state stamp sits, so a listener reads it without decoding.
"""

import struct

from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.writer import TYPESTORE
from cnf_fuzzy_ros.core import topic_contract
from cnf_fuzzy_ros.core.joint_order import JointOrder, MissingJoints
import numpy as np
from rosbags.typesys import get_typestore

__all__ = ['FixedLayout', 'internals_stamp_offset', 'TopicDecoder']

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_CDR_LE = b'\x00\x01\x00\x00'


def _align(position, size):
    return position + (-position % size)


def _skip_string(body, position):
    position = _align(position, 4)
    return position + 4 + _U32.unpack_from(body, position)[0]


def _float_sequence(body, position):
    """Return (position after it, (data offset, count)) of the float64[] at ``position``."""
    position = _align(position, 4)
    count = _U32.unpack_from(body, position)[0]
    position += 4
    if count:
        position = _align(position, 8)
    return position + 8 * count, (position, count)


def _joint_state_fields(raw):
    """Return [(offset in raw, count)] of JointState's position, velocity, effort."""
    body = memoryview(raw)[4:]
    position = _align(_skip_string(body, 8), 4)  # after stamp and frame_id
    names = _U32.unpack_from(body, position)[0]
    position += 4
    for _ in range(names):
        position = _skip_string(body, position)
    fields = []
    for _ in range(3):
        position, (offset, count) = _float_sequence(body, position)
        fields.append((offset + 4, count))
    return fields


def _multiarray_fields(raw):
    """Return [(offset in raw, count)] of Float64MultiArray's data."""
    body = memoryview(raw)[4:]
    dims = _U32.unpack_from(body, 0)[0]
    position = 4
    for _ in range(dims):
        position = _align(_skip_string(body, position), 4) + 8  # label, size, stride
    position = _align(position, 4) + 4  # data_offset
    _, (offset, count) = _float_sequence(body, position)
    return [(offset + 4, count)]


def _take_fields(raws, fields, stamped):
    """
    Take float64 fields (and the header stamp) of same-length messages as arrays.

    Returns (stamps [ns] or None, [array (n, count) per field], rows whose bytes outside
    those fields equal the first message's).
    """
    length = len(raws[0])
    table = np.frombuffer(b''.join(raws), dtype=np.uint8).reshape(len(raws), length)
    fixed = np.ones(length, dtype=bool)
    if stamped:
        fixed[4:12] = False
    for offset, count in fields:
        fixed[offset:offset + 8 * count] = False
    same = (table[:, fixed] == table[0, fixed]).all(axis=1)
    values = [np.ascontiguousarray(table[:, offset:offset + 8 * count]).view('<f8')
              for offset, count in fields]
    stamps = None
    if stamped:
        head = np.ascontiguousarray(table[:, 4:12])
        stamps = head[:, :4].view('<i4')[:, 0].astype(np.int64) * 1_000_000_000 \
            + head[:, 4:].view('<u4')[:, 0]
    return stamps, values, same


def _same_length_groups(raws):
    groups = {}
    for i, raw in enumerate(raws):
        groups.setdefault(len(raw), []).append(i)
    return list(groups.values())


class TopicDecoder:
    """Decode the raw messages of one topic into arrays keyed and ordered as needed."""

    def __init__(self, path, topic, msgtype, joints=None):
        self.path, self.topic, self.msgtype = path, topic, msgtype
        self.order = JointOrder(joints or ())
        self._deserialize = get_typestore(TYPESTORE).deserialize_cdr

    def message(self, raws, i):
        try:
            return self._deserialize(raws[i], self.msgtype)
        except Exception as error:
            raise BagError(f'{self.path}: message {i + 1} on {self.topic} is corrupt: '
                           f'{error}') from None

    def _fields(self, raw, finder):
        try:
            return finder(raw) if bytes(raw[:4]) == _CDR_LE else None
        except struct.error:
            return None

    def _joint_index(self, message, i):
        """Index array of the configured joints in ``message.name`` (JointOrder)."""
        try:
            return np.asarray(self.order.indices(message.name))
        except MissingJoints as error:
            problems = []
            if error.missing:
                problems.append(f'missing configured joint(s) {error.missing}')
            if error.repeated:
                problems.append(f'naming {error.repeated} more than once')
            raise BagError(
                f'{self.path}: {self.topic} message {i + 1} names joints '
                f"{list(message.name)}, {' and '.join(problems)} (the joints come from the "
                "config's `joints`)") from None

    def joint_states(self, raws, what):
        """
        Return {stamp_ns: value} for JointState messages, in the configured joint order.

        ``what``: 'state' gives (position, velocity), 'effort' the effort.
        """
        out = {}
        for rows in _same_length_groups(raws):
            first = self.message(raws, rows[0])
            index = self._joint_index(first, rows[0])
            group = [raws[i] for i in rows]
            fields = self._fields(group[0], _joint_state_fields)
            same = np.zeros(len(rows), dtype=bool)
            if fields is not None:
                stamps, (pos, vel, eff), same = _take_fields(group, fields, True)
                expected = (first.position, first.velocity, first.effort)
                if not all(len(v[0]) == len(e) and np.array_equal(v[0], e, equal_nan=True)
                           for v, e in zip((pos, vel, eff), expected)):
                    same[:] = False
            for k, i in enumerate(rows):
                if same[k]:
                    out[int(stamps[k])] = (pos[k, index], vel[k, index]) if what == 'state' \
                        else eff[k, index]
                    continue
                message = self.message(raws, i)
                row_index = self._joint_index(message, i)
                stamp = topic_contract.stamp_ns(message.header.stamp.sec,
                                                message.header.stamp.nanosec)
                try:
                    out[stamp] = (message.position[row_index], message.velocity[row_index]) \
                        if what == 'state' else message.effort[row_index]
                except IndexError:
                    raise BagError(f'{self.path}: {self.topic} message {i + 1} has fewer '
                                   'positions, velocities or efforts than joint names') \
                        from None
        return out

    def internals(self, raws):
        """
        Return the data arrays of Float64MultiArray messages, in bag order.

        Every message must hold the fields of topic_contract.internals_fields(n) for one
        joint count n: the one its layout label names (when it has a label), else the
        one its width gives.  Raises BagError otherwise.
        """
        out = [None] * len(raws)
        n_joints = None
        for rows in _same_length_groups(raws):
            first = self.message(raws, rows[0])
            n_joints = _check_layout(self.path, self.topic, first, rows[0], n_joints)
            group = [raws[i] for i in rows]
            fields = self._fields(group[0], _multiarray_fields)
            same = np.zeros(len(rows), dtype=bool)
            if fields is not None:
                _, (data,), same = _take_fields(group, fields, False)
                if not np.array_equal(data[0], first.data, equal_nan=True):
                    same[:] = False
            for k, i in enumerate(rows):
                out[i] = data[k] if same[k] else self.message(raws, i).data
        if n_joints is None:
            return out
        width = len(topic_contract.internals_fields(n_joints))
        for i, row in enumerate(out):
            if len(row) != width:
                raise BagError(f'{self.path}: {self.topic} message {i + 1} has {len(row)} '
                               f'entries, expected {width} (topic_contract.internals_fields('
                               f'{n_joints}))')
        return out


def _check_layout(path, topic, message, index, n_joints):
    """
    Return the joint count of one internals message; refuse a label that is not ours.

    The count comes from its layout label (topic_contract.joints_of_label), or, without
    a label, from its width; ``n_joints`` is the count of the messages before (or None),
    which it must equal.
    """
    dims = message.layout.dim
    label = dims[0].label if len(dims) else ''
    try:
        found = topic_contract.joints_of_label(label) if label \
            else topic_contract.joints_of_width(len(message.data))
    except ValueError as error:
        raise BagError(f'{path}: {topic} message {index + 1}: {error} (another version?)') \
            from None
    if n_joints is not None and found != n_joints:
        raise BagError(f'{path}: {topic} message {index + 1} holds the internals of '
                       f'{found} joints, its other messages those of {n_joints}')
    return found


class FixedLayout:
    """
    A serialized message of fixed layout whose stamp and float64[] fields are rewritten.

    ``raw``: one little-endian CDR message whose first field is a std_msgs/Header or a
    builtin_interfaces/Time; ``fields``: [(offset in raw, count)] of its float64[]
    fields.  :meth:`pack` returns the bytes of the same message with a new stamp and new
    numbers: what rosbags serializes for those values (a unit test checks it, and that
    rclpy reads them back).  Build one with :meth:`joint_state` or :meth:`clock`.
    """

    def __init__(self, raw, fields=()):
        if bytes(raw[:4]) != _CDR_LE:
            raise ValueError('not a little-endian CDR message')
        self.buffer = bytearray(raw)
        self.fields = tuple((struct.Struct(f'<{count}d'), offset) for offset, count in fields)

    @classmethod
    def joint_state(cls, names, position=True, velocity=True):
        """
        Return the layout of a sensor_msgs/JointState of ``names``.

        Its fields are position, velocity and effort, one entry per name; without
        ``position`` (``velocity``) that sequence is empty, as in plant_sim's F message.
        """
        ts = get_typestore(TYPESTORE)
        types = ts.types
        n = len(names)
        header = types['std_msgs/msg/Header'](
            stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='')
        message = types['sensor_msgs/msg/JointState'](
            header=header, name=list(names), position=np.zeros(n if position else 0),
            velocity=np.zeros(n if velocity else 0), effort=np.zeros(n))
        raw = ts.serialize_cdr(message, 'sensor_msgs/msg/JointState')
        return cls(raw, _joint_state_fields(raw))

    @classmethod
    def clock(cls):
        """Return the layout of a rosgraph_msgs/Clock (the stamp is all of it)."""
        ts = get_typestore(TYPESTORE)
        types = ts.types
        message = types['rosgraph_msgs/msg/Clock'](
            clock=types['builtin_interfaces/msg/Time'](sec=0, nanosec=0))
        return cls(ts.serialize_cdr(message, 'rosgraph_msgs/msg/Clock'))

    def pack(self, sec, nanosec, *values):
        """Return the message stamped (sec, nanosec) with ``values`` (one per field)."""
        buffer = self.buffer
        _STAMP.pack_into(buffer, 4, sec, nanosec)
        for (layout, offset), numbers in zip(self.fields, values):
            layout.pack_into(buffer, offset, *numbers)
        return bytes(buffer)


def internals_stamp_offset(raw):
    """
    Return the offset in ``raw`` of a Float64MultiArray's data (its first float64).

    An internals row (topic_contract.internals_fields) starts with the state stamp's sec
    and nanosec, so ``struct.unpack_from('<2d', raw, offset)`` reads them; the offset is
    the same for every message of one layout (one length).
    """
    return _multiarray_fields(raw)[0][0]
