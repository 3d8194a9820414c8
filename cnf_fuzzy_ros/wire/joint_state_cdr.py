"""
Reading a serialized sensor_msgs/JointState without building its Python message.

ROS-free.  rclpy's conversion of a state to its Python message (a JointState, two
Headers, three Times) costs 17 us in a tight loop and about 30 us more per callback in
the controller (measured on the development machine, under load); the fields the
controller needs (header.stamp, name, position, velocity, and effort) are read here
from the CDR bytes (wire.cdr_primitives), in about 2.5 us, as rclpy would give them:
names a list of str, the three arrays array('d'), so that input_validation sees the
same values of the same types.

A driver sends one layout message after message (frame_id, names, array lengths), so
:class:`JointStateReader` keeps the last layout: a message whose encapsulation,
frame_id, names and three counts are the last one's bytes (padding aside) is read at
its offsets (the stamp and three arrays), any other is decoded field by field and
becomes the kept layout.  Anything a driver may send is read: names in any order, extra
joints, empty arrays, frame_id of any length; trailing bytes after effort are ignored,
as rclpy ignores them.  Bytes that are not such a message raise CdrError naming what
is wrong (truncated, a count beyond the end); another encapsulation than CDR_LE raises
CdrEncodingError, for the caller to take rclpy's deserializer.
"""

from array import array
from collections import namedtuple
from operator import itemgetter
import struct
import sys

from cnf_fuzzy_ros.wire.cdr_primitives import align, CdrEncodingError, CdrError
from cnf_fuzzy_ros.wire.cdr_primitives import check_encapsulation, float64_sequences, read_stamp
from cnf_fuzzy_ros.wire.cdr_primitives import read_strings, skip_header, skip_string, STAMP, U32

__all__ = ['CdrEncodingError', 'CdrError', 'JointStateFields', 'JointStateReader']

#: What the controller takes from a JointState: header.stamp as (sec, nanosec), name (a
#: list of str, one object for every message of a layout: read it, do not change it),
#: and position, velocity, effort (array('d'), empty when not sent).
JointStateFields = namedtuple('JointStateFields',
                              'sec nanosec names position velocity effort')

_NATIVE_LITTLE = sys.byteorder == 'little'


def _float64_array(raw, offset, count):
    """Return ``count`` little-endian float64 at ``offset`` of ``raw`` as an array('d')."""
    values = array('d')
    if count:
        values.frombytes(raw[offset:offset + 8 * count])
        if not _NATIVE_LITTLE:
            values.byteswap()
    return values


def _spans(body, counts):
    """
    Return the body's (start, end) spans that fix its layout: frame_id, names, counts.

    The padding between them is left out: serializers leave those bytes as they were
    (rclpy's serialize_message leaves whatever the buffer held), so they may change
    from one message of a layout to the next.
    """
    at = STAMP.size                          # frame_id
    spans = [(at, skip_string(body, at))]
    at = align(spans[-1][1], 4)              # the name count
    (count,) = U32.unpack_from(body, at)
    spans.append((at, at + 4))
    at += 4
    for _ in range(count):
        at = align(at, 4)
        spans.append((at, skip_string(body, at)))
        at = spans[-1][1]
    spans += [(c, c + 4) for c in counts]
    merged = [spans[0]]
    for start, end in spans[1:]:
        if start == merged[-1][1]:
            merged[-1] = (merged[-1][0], end)
        else:
            merged.append((start, end))
    return merged


class _Layout:
    """Where one message's fields sit, and the bytes that must match for them to."""

    def __init__(self, raw, names, counts, starts, sizes, end):
        self.names = names
        body = memoryview(raw)[4:]
        # one C call gives a message's bytes at every span: encapsulation kind, frame_id,
        # names, the three counts; equal bytes there give an equal layout
        slices = [slice(0, 2)] + [slice(4 + a, 4 + b) for a, b in _spans(body, counts)]
        self.key_bytes = itemgetter(*slices)
        self.key = self.key_bytes(raw)
        self.fields = [(0 if start is None else 4 + start, size)
                       for start, size in zip(starts, sizes)]
        self.end = 4 + end    # raw length the fields need


class JointStateReader:
    """Reads the serialized JointStates of one subscription, with the last layout kept."""

    def __init__(self):
        self.layout = None
        self.decoded = 0      # messages decoded field by field (the rest read at offsets)

    def read(self, raw):
        """
        Return the :class:`JointStateFields` of the serialized JointState ``raw``.

        ``raw``: bytes (what a raw subscription gives).  CdrEncodingError for another
        encapsulation than CDR_LE, CdrError for bytes that are not a JointState (the
        message says why); never another exception.
        """
        layout = self.layout
        if layout is not None and len(raw) >= layout.end and layout.key_bytes(raw) == layout.key:
            sec, nanosec = STAMP.unpack_from(raw, 4)
            (p, pn), (v, vn), (e, en) = layout.fields
            return JointStateFields(sec, nanosec, layout.names, _float64_array(raw, p, pn),
                                    _float64_array(raw, v, vn), _float64_array(raw, e, en))
        return self._decode(raw)

    def _decode(self, raw):
        """Decode ``raw`` field by field; keep its layout for the messages after it."""
        check_encapsulation(raw)
        body = memoryview(raw)[4:]
        counts, starts = [], []
        try:
            sec, nanosec = read_stamp(body)
            names, at = read_strings(body, skip_header(body))
            fields, at = float64_sequences(body, at, 3, counts, starts)
        except (struct.error, CdrError) as error:
            raise CdrError(f'truncated or malformed JointState ({len(raw)} bytes): '
                           f'{error}') from None
        self.decoded += 1
        sizes = [len(values) for values in fields]
        layout = self.layout = _Layout(raw, names, counts, starts, sizes, at)
        return JointStateFields(sec, nanosec, names,
                                *(_float64_array(raw, offset, size)
                                  for offset, size in layout.fields))
