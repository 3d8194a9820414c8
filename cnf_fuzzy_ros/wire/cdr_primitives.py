"""
The primitives of little-endian CDR (XCDR1) as ROS 2 serializes messages (ROS-free).

Struct only, so that every layer may import it: wire.cdr_layout writes and indexes the
package's fixed-layout messages with it, wire.trajectory_cdr and
wire.joint_state_cdr read the controller's inputs with it.

The encoding (rmw_fastrtps and rclpy's serialize_message): a 4-byte encapsulation
header (representation CDR_LE = 00 01, two option bytes), then the body, each primitive
aligned to its size counted from the start of the body; a string is a uint32 length
(with the NUL) and its bytes; a sequence a uint32 count and its items.  Padding bytes
hold whatever the serializer's buffer held (rclpy's serialize_message leaves them as
they were), so a layout is recognized without them (wire.joint_state_cdr).
Positions here are offsets into the body (``memoryview(raw)[4:]``).  A read past the
end raises struct.error or :class:`CdrError`; callers turn both into their own
rejection.
"""

import struct

__all__ = ['align', 'CDR_LE', 'CdrEncodingError', 'CdrError', 'check_encapsulation',
           'float64_sequence', 'float64_sequences', 'float64s', 'put_string', 'put_u32',
           'read_stamp', 'read_strings', 'read_u32',
           'skip_header', 'skip_string', 'STAMP', 'U32']

U32 = struct.Struct('<I')
STAMP = struct.Struct('<iI')                   # builtin_interfaces/Time: sec, nanosec
CDR_LE = b'\x00\x01\x00\x00'                   # encapsulation CDR_LE, no options
_CDR_LE_KIND = b'\x00\x01'
_FLOAT64S = {}                                 # count -> struct of that many float64
_unpack_u32 = U32.unpack_from


class CdrError(ValueError):
    """The bytes are not a message of the expected type in little-endian CDR."""


class CdrEncodingError(CdrError):
    """Another encapsulation than CDR_LE (big endian, XCDR2): a full deserializer's job."""


def check_encapsulation(raw):
    """Raise CdrEncodingError unless ``raw`` starts with the CDR_LE encapsulation kind."""
    if len(raw) < 4:
        raise CdrError(f'{len(raw)} bytes, fewer than the 4-byte encapsulation header')
    if raw[:2] != _CDR_LE_KIND:
        raise CdrEncodingError('not a little-endian CDR (XCDR1) message')


def align(position, size):
    """Return ``position`` rounded up to a multiple of ``size`` (CDR alignment)."""
    return position + (-position % size)


def float64s(count):
    """Return the struct of ``count`` little-endian float64 (kept per count)."""
    codec = _FLOAT64S.get(count)
    if codec is None:
        codec = _FLOAT64S[count] = struct.Struct(f'<{count}d')
    return codec


def read_u32(body, position):
    """Return (the uint32 at ``position`` aligned to 4, the position after it)."""
    position += -position % 4
    return U32.unpack_from(body, position)[0], position + 4


def read_stamp(body, position=0):
    """Return (sec, nanosec) of the builtin_interfaces/Time at ``position`` (aligned)."""
    return STAMP.unpack_from(body, position + (-position % 4))


def skip_string(body, position):
    """Return the position after the string at ``position`` (its bytes are not checked)."""
    position += -position % 4
    length = _unpack_u32(body, position)[0]
    position += 4 + length
    if position > len(body):
        raise CdrError(f'a string of {length} bytes runs past the end of the message')
    return position


def read_strings(body, position):
    """
    Return (the string[] at ``position`` as a list of str, the position after it).

    Each string as rclpy reads it: up to the first NUL (the terminator, or an embedded
    one), invalid UTF-8 replaced, a length of 0 the empty string.
    """
    position += -position % 4
    count = _unpack_u32(body, position)[0]
    position += 4
    size = len(body)
    if 4 * count > size - position:            # each string takes 4 bytes at least
        raise CdrError(f'{count} strings cannot fit in the rest of the message')
    strings = []
    for _ in range(count):
        position += -position % 4
        length = _unpack_u32(body, position)[0]
        position += 4
        end = position + length
        if end > size:
            raise CdrError(f'a string of {length} bytes runs past the end of the message')
        # without the terminating NUL; an embedded one ends the C string too
        text = str(body[position:end - 1 if length and body[end - 1] == 0 else end],
                   'utf-8', 'replace')
        strings.append(text.partition('\x00')[0] if '\x00' in text else text)
        position = end
    return strings, position


def float64_sequence(body, position):
    """Return (position after it, (body offset of its data, count)) of a float64[]."""
    position += -position % 4
    count = _unpack_u32(body, position)[0]     # read_u32, inline: called per point
    position += 4
    if count:
        position += -position % 8
        if position + 8 * count > len(body):
            raise CdrError(f'a float64[{count}] runs past the end of the message')
    return position + 8 * count, (position, count)


def float64_sequences(body, position, number, counts=None, starts=None):
    """
    Return ([each of ``number`` consecutive float64[] as a tuple], the position after).

    One call for a message's run of float64[] fields (JointState's position, velocity,
    effort; a JointTrajectoryPoint's four), as a reader calls it per message or point.
    The lists ``counts`` and ``starts``, if given, get the body offset of each count and
    of each first value (None for an empty sequence).
    """
    end = len(body)
    fields = []
    for _ in range(number):
        position += -position % 4
        if counts is not None:
            counts.append(position)
        count = _unpack_u32(body, position)[0]
        position += 4
        if count:
            position += -position % 8
            if position + 8 * count > end:
                raise CdrError(f'a float64[{count}] runs past the end of the message')
            fields.append(float64s(count).unpack_from(body, position))
            if starts is not None:
                starts.append(position)
            position += 8 * count
        else:
            fields.append(())
            if starts is not None:
                starts.append(None)
    return fields, position


def skip_header(body):
    """Return the position after the std_msgs/Header the body starts with (stamp, frame_id)."""
    return skip_string(body, STAMP.size)


def put_u32(body, value):
    """Append the uint32 ``value`` to the bytearray ``body``, aligned to 4."""
    body.extend(bytes(-len(body) % 4))
    body.extend(U32.pack(value))


def put_string(body, text):
    """Append the string ``text`` (length with the NUL, bytes, NUL) to ``body``."""
    data = text.encode() + b'\x00'
    put_u32(body, len(data))
    body.extend(data)
