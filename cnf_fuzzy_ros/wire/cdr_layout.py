"""
The CDR layout of the package's fixed-layout messages: field offsets, and writing them.

ROS-free and light (struct only, through wire.cdr_primitives; no rosbags, no numpy),
so that plant_sim can import it.  Little-endian CDR as rclpy sends it
(wire.cdr_primitives: a 4-byte encapsulation header, then the fields, each aligned to
its size from the end of that header; a string is a uint32 length (with the NUL) and
its bytes and NUL; a sequence a uint32 count and its items).

bags.cdr reads bags with the offsets found here.  :class:`FixedLayout` goes the other
way: a publisher whose messages keep one layout (plant_sim's joint states, F and
/clock) lays one message out once, then rewrites only its stamp and numbers in place and
publishes the bytes, at a third of the cost of converting a Python message each period.
:func:`internals_stamp_offset` finds where an internals row's state stamp sits, so a
listener reads it without decoding.
"""

import struct

from cnf_fuzzy_ros.wire.cdr_primitives import CDR_LE, CdrError, float64_sequence, float64s
from cnf_fuzzy_ros.wire.cdr_primitives import put_string, put_u32, read_u32, skip_header
from cnf_fuzzy_ros.wire.cdr_primitives import skip_string, STAMP

__all__ = ['FixedLayout', 'internals_stamp_offset', 'joint_state_fields', 'multiarray_data',
           'multiarray_fields']


def _offsets(finder):
    """Wrap a field finder: bytes that end before their counts say raise struct.error."""
    def find(raw):
        try:
            return finder(memoryview(raw)[4:])
        except CdrError as error:   # the callers' contract (bags.cdr, multiarray_data)
            raise struct.error(str(error)) from None
    find.__doc__ = finder.__doc__
    return find


@_offsets
def joint_state_fields(body):
    """Return [(offset in raw, count)] of JointState's position, velocity, effort."""
    names, position = read_u32(body, skip_header(body))
    for _ in range(names):
        position = skip_string(body, position)
    fields = []
    for _ in range(3):
        position, (offset, count) = float64_sequence(body, position)
        fields.append((offset + 4, count))
    return fields


@_offsets
def multiarray_fields(body):
    """Return [(offset in raw, count)] of Float64MultiArray's data."""
    dims, position = read_u32(body, 0)
    for _ in range(dims):
        position = skip_string(body, position)     # label
        position = read_u32(body, read_u32(body, position)[1])[1]   # size, stride
    position = read_u32(body, position)[1]          # data_offset
    _, (offset, count) = float64_sequence(body, position)
    return [(offset + 4, count)]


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
        if bytes(raw[:4]) != CDR_LE:
            raise ValueError('not a little-endian CDR message')
        self.buffer = bytearray(raw)
        self.fields = tuple((float64s(count), offset) for offset, count in fields)

    @classmethod
    def joint_state(cls, names, position=True, velocity=True):
        """
        Return the layout of a sensor_msgs/JointState of ``names``, stamp 0, frame ''.

        Its fields are position, velocity and effort, one entry per name; without
        ``position`` (``velocity``) that sequence is empty, as in plant_sim's F message.
        """
        n = len(names)
        body = bytearray(STAMP.pack(0, 0))
        put_string(body, '')                        # header.frame_id
        put_u32(body, n)
        for name in names:
            put_string(body, name)
        for count in (n if position else 0, n if velocity else 0, n):
            put_u32(body, count)
            if count:
                body.extend(bytes(-len(body) % 8))   # float64 aligned to 8 in the body
                body.extend(bytes(8 * count))
        raw = CDR_LE + bytes(body)
        return cls(raw, joint_state_fields(raw))

    @classmethod
    def clock(cls):
        """Return the layout of a rosgraph_msgs/Clock (the stamp is all of it)."""
        return cls(CDR_LE + STAMP.pack(0, 0))

    def pack(self, sec, nanosec, *values):
        """Return the message stamped (sec, nanosec) with ``values`` (one per field)."""
        buffer = self.buffer
        STAMP.pack_into(buffer, 4, sec, nanosec)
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
    return multiarray_fields(raw)[0][0]


def multiarray_data(raw):
    """
    Return the data of a serialized std_msgs/Float64MultiArray as a tuple of floats.

    None when ``raw`` is not little-endian CDR (the caller deserializes it another way);
    ValueError naming what is wrong when the bytes end before their own counts say.
    """
    if len(raw) >= 4 and bytes(raw[:4]) != CDR_LE:
        return None
    try:
        ((offset, count),) = multiarray_fields(raw)
        if offset + 8 * count > len(raw):
            raise struct.error
        return struct.unpack_from(f'<{count}d', raw, offset)
    except struct.error:
        raise ValueError(f'a Float64MultiArray of {len(raw)} bytes ends before its '
                         'counts say') from None
