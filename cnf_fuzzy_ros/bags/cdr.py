"""
Decoding the CDR messages of a bag into numpy arrays, fast (ROS-free).

Messages of one publisher share their layout (length, joint names, array label), so one
message per layout is parsed, its field offsets are checked against rosbags'
deserializer, and the numbers of all messages whose other bytes are the same are taken
as arrays at once.  A message that differs is deserialized on its own.  Joint states
are mapped by joint name (wire.joint_order.JointOrder) into the configured joint order.

The field offsets come from wire.cdr_layout, which also writes such messages.
"""

import struct

from cnf_fuzzy_ros.bags.storage import BagError
from cnf_fuzzy_ros.bags.writer import TYPESTORE
from cnf_fuzzy_ros.wire import topic_contract
from cnf_fuzzy_ros.wire.cdr_layout import joint_state_fields, multiarray_fields
from cnf_fuzzy_ros.wire.cdr_primitives import CDR_LE
from cnf_fuzzy_ros.wire.joint_order import JointOrder, MissingJoints
import numpy as np
from rosbags.typesys import get_typestore

__all__ = ['TopicDecoder']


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
            return finder(raw) if bytes(raw[:4]) == CDR_LE else None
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
            fields = self._fields(group[0], joint_state_fields)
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
            fields = self._fields(group[0], multiarray_fields)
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
