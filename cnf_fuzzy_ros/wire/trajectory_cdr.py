"""
Reading a serialized trajectory_msgs/JointTrajectory without building its Python message.

ROS-free.  rclpy turns a 101-point window into 101 JointTrajectoryPoint objects (about
4 ms on the development machine, a stall of four 1 kHz periods of the controller).
Here the fields the controller uses (header.stamp, joint_names, and per point
positions, velocities, accelerations and time_from_start; frame_id and effort are
skipped) are read straight from the CDR bytes:

- :func:`decode_joint_trajectory`: any message, point by point (``struct``);
- :class:`WindowReader`: the windows of one publisher share their layout (lengths of
  frame_id, names and every array), so the first message of a layout is decoded point
  by point and its offsets kept; a later message whose length, names and every count
  match is read as numpy arrays at those offsets at once (a short message, a single
  point say, is decoded point by point: cheaper there);
- safety.input_validation.checked_points takes a :class:`Window`'s arrays through the
  controller's input checks at once.

Layout: the XCDR1 encoding of ROS 2, read with wire.cdr_primitives (a 4-byte
encapsulation header, then each primitive aligned to its size from the start of the
body, sequences as a uint32 count followed by the items, strings as a uint32 length
including the NUL).
"""

import struct

from cnf_fuzzy_ros.wire.cdr_primitives import CdrEncodingError, CdrError, check_encapsulation
from cnf_fuzzy_ros.wire.cdr_primitives import float64_sequences, read_stamp, read_strings, read_u32
from cnf_fuzzy_ros.wire.cdr_primitives import skip_header, STAMP
import numpy as np

__all__ = ['CdrEncodingError', 'CdrError', 'decode_joint_trajectory', 'Window', 'WindowReader']


#: Shorter messages (single points, windows of a few points) are decoded point by point:
#: up to about 11 points of 2 joints (1020 bytes) numpy's per-call overhead costs as
#: much as it saves (measured on the development machine).
SMALL_MESSAGE_BYTES = 1100


def decode_joint_trajectory(raw, offsets=None):
    """
    Return (stamp_ns, joint_names, [(time_ns, positions, velocities, accelerations)]).

    ``raw``: the serialized message (bytes).  time_ns = header.stamp +
    time_from_start [ns]; the value fields are tuples of floats (empty when the message
    has none).  Raises CdrError (CdrEncodingError for another encoding) for bytes that
    are not such a message, truncated say.  ``offsets``, a list, gets per point the
    body offsets of the four counts, of the first value of positions, velocities and
    accelerations (None when empty) and of time_from_start, and at the end the offset
    where the points begin.
    """
    body = memoryview(raw)[4:]
    stamp, names, count, at = _head(raw, body)
    try:
        points_at = at
        points = []
        for _ in range(count):
            if offsets is None:
                counts = values = None
            else:
                counts, values = [], []
            # positions, velocities, accelerations, effort
            fields, at = float64_sequences(body, at, 4, counts, values)
            at += -at % 4
            if offsets is not None:
                offsets.append((counts, values[:3], at))
            sec, nanosec = read_stamp(body, at)
            at += STAMP.size
            points.append((stamp + sec * 1_000_000_000 + nanosec, *fields[:3]))
        if offsets is not None:
            offsets.append(points_at)
    except (struct.error, CdrError) as error:
        raise CdrError(f'truncated or malformed JointTrajectory: {error}') from None
    return stamp, names, points


def _head(raw, body):
    """Return (stamp [ns], joint_names, point count, body offset of the first point)."""
    check_encapsulation(raw)
    try:
        sec, nanosec = read_stamp(body)
        names, at = read_strings(body, skip_header(body))
        count, at = read_u32(body, at)
    except (struct.error, CdrError) as error:
        raise CdrError(f'truncated or malformed JointTrajectory: {error}') from None
    return sec * 1_000_000_000 + nanosec, names, count, at


class Window:
    """One message as arrays: stamp [ns], names, times [ns] (N,), values (N, joints) or None."""

    def __init__(self, stamp, names, times, positions, velocities, accelerations,
                 point_list=None):
        self.stamp, self.names, self.times = stamp, names, times
        self.positions, self.velocities = positions, velocities
        self.accelerations = accelerations
        self.point_list = point_list   # the decoded points when the arrays are None

    def points(self):
        """Return the points as decode_joint_trajectory gives them (the checked path)."""
        if self.point_list is not None:
            return self.point_list
        rows = [() if a is None else a.tolist() for a in
                (self.positions, self.velocities, self.accelerations)]
        return [(int(t), *(r[i] if r else () for r in rows))
                for i, t in enumerate(self.times.tolist())]


class _Layout:
    """The offsets of one message layout, as indices into the body's words and doubles."""

    def __init__(self, raw, offsets, names):
        per_point, points_at = offsets[:-1], offsets[-1]
        # (padding bytes are not part of a layout: the serializer leaves them as they were)
        self.length, self.names, self.points_at = len(raw), names, points_at
        self.count_words = np.array([c for c, _, _ in per_point], dtype=np.intp) // 4
        self.sec_words = np.array([s for _, _, s in per_point], dtype=np.intp) // 4
        self.nanosec_words = self.sec_words + 1
        self.values = []   # per field: the first value's index into the doubles, or None
        self.uniform = bool(per_point)
        for field in range(3):
            starts = [v[field] for _, v, _ in per_point]
            if len({s is None for s in starts}) > 1:
                self.uniform = False   # some points have the field, some not
                return
            self.values.append(None if starts[0] is None
                               else np.array(starts, dtype=np.intp) // 8)


class WindowReader:
    """Reads the windows of one publisher as arrays, with the layout of the last one kept."""

    def __init__(self):
        self.layout = None
        self.expected_counts = None

    def read(self, raw):
        """Return the message ``raw`` (bytes) as a :class:`Window`; CdrError if unreadable."""
        if len(raw) < SMALL_MESSAGE_BYTES:   # a few points: numpy would cost more
            return _window_of(*decode_joint_trajectory(raw))
        layout = self.layout
        if layout is not None and len(raw) == layout.length:
            stamp, names, _, points_at = _head(raw, memoryview(raw)[4:])
            words = np.frombuffer(raw, dtype='<u4', offset=4, count=(len(raw) - 4) // 4)
            if (points_at == layout.points_at and names == layout.names
                    and np.array_equal(words[layout.count_words], self.expected_counts)):
                return self._arrays(stamp, words, raw, layout)
        offsets = []
        stamp, names, points = decode_joint_trajectory(raw, offsets)
        self.layout = layout = _Layout(raw, offsets, names)
        words = np.frombuffer(raw, dtype='<u4', offset=4, count=(len(raw) - 4) // 4)
        self.expected_counts = words[layout.count_words].copy()
        sizes = {tuple(len(f) for f in p[1:]) for p in points}
        if not layout.uniform or len(sizes) > 1:
            self.layout = None
            return _window_of(stamp, names, points)
        return self._arrays(stamp, words, raw, layout)

    @staticmethod
    def _arrays(stamp, words, raw, layout):
        sec = words[layout.sec_words].astype(np.int64)
        sec[sec >= 2 ** 31] -= 2 ** 32                     # int32
        times = stamp + sec * 1_000_000_000 + words[layout.nanosec_words].astype(np.int64)
        doubles = np.frombuffer(raw, dtype='<f8', offset=4, count=(len(raw) - 4) // 8)
        fields = []
        for field, base in enumerate(layout.values):
            if base is None:
                fields.append(None)
                continue
            size = int(words[layout.count_words[0, field]])   # counts checked: all equal
            fields.append(doubles[base[:, None] + np.arange(size)])
        return Window(stamp, layout.names, times, *fields)


def _window_of(stamp, names, points):
    """Return a Window of points whose arrays differ in length (kept as the point list)."""
    return Window(stamp, names, np.array([p[0] for p in points], dtype=np.int64),
                  None, None, None, points)
