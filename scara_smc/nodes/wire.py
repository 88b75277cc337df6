"""The per-period messages as serialized bytes: published and read without building a Python
message.

rclpy converts a message between its Python object and the C struct on every publish and
take, field by field: a large share of what a publication or a take costs here
(bench/publish_cost.py compares a JointState published as a message and as bytes). A
message of a fixed shape (the same names, frame and array lengths every period) has its
numbers at fixed byte offsets of its serialization: ``MessageLayout`` finds them once, by
serializing a template with marker values through rclpy's own serializer, and then writes
and reads only those bytes. What is written here of CDR is its alignment rule (``padding``),
which rclpy's deserializer checks in test_wire: the padding a DDS writer sends as zeros.

Publishing bytes (``Publisher.publish(bytes)``) and raw subscriptions (``raw=True``) are
rclpy's own API. A received message of another shape (a driver with other joint names, a
fuzzer's malformed one) is not read at the offsets: ``decode`` returns None and the node
deserializes it as any message, so the checks and the errors are the same for every input.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Sequence

from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

_NS_PER_S = 1_000_000_000
# A marker's bytes are those of a double in [1, 2) with this mantissa pattern (times the
# field's index + 1): unlikely to occur anywhere else in a small message; the search checks it.
_MARKER_MANTISSA = 0x0_9E37_79B9_7F4A
_STAMP_MARKER = (0x1A2B3C4D, 0x0E1F2A3B)  # (sec, nanosec)


def _marker(index: int) -> float:
    bits = 0x3FF0_0000_0000_0000 | ((_MARKER_MANTISSA * (index + 1)) & 0xF_FFFF_FFFF_FFFF)
    return struct.unpack('<d', struct.pack('<Q', bits))[0]


# sizes of the CDR primitive types, bytes; each is aligned to its size (from the stream's
# start, after the 4-byte encapsulation header)
_PRIMITIVE_SIZES = {'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2,
                    'uint16': 2, 'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8, 'uint64': 8,
                    'double': 8}
_ENCAPSULATION = 4


def padding(msg: Any) -> tuple[set[int], int]:
    """(offsets of the bytes of ``msg``'s serialization that carry nothing, its length):
    the encapsulation's options and the alignment padding in front of each primitive, walked
    through the message's own field types (``get_fields_and_field_types``). The length is
    what a DDS writer sends (rclpy's serialize_message may give a few bytes more)."""
    found = {2, 3}
    offset = _ENCAPSULATION

    def align(size: int) -> None:
        nonlocal offset
        while (offset - _ENCAPSULATION) % size:
            found.add(offset)
            offset += 1

    def walk(value: Any, kind: str) -> None:
        nonlocal offset
        if kind.startswith('sequence<'):
            element = kind[len('sequence<'):-1].split(',')[0].strip()
            align(4)
            offset += 4
            for item in value:
                walk(item, element)
        elif kind.endswith(']'):
            element = kind[:kind.index('[')]
            for item in value:
                walk(item, element)
        elif kind == 'string' or kind.startswith('string<'):
            align(4)
            offset += 4 + len(value.encode()) + 1
        elif kind in _PRIMITIVE_SIZES:
            align(_PRIMITIVE_SIZES[kind])
            offset += _PRIMITIVE_SIZES[kind]
        elif '/' in kind:
            for name, field_kind in value.get_fields_and_field_types().items():
                walk(getattr(value, name), field_kind)
        else:
            raise ValueError(f'{type(msg).__name__}: no CDR walk for the field type {kind}')

    walk(msg, 'message/' + type(msg).__name__)
    return found, offset


def serialized(msg: Any) -> bytes:
    """``msg`` serialized as a Fast DDS writer sends it: padding zero, no bytes after its end
    (rclpy's serialize_message leaves whatever its buffer held in the padding, and may give a
    few bytes more), so that two writers of the same message send the same bytes."""
    return _zero_padding(serialize_message(msg), *padding(msg))


def _zero_padding(raw: bytes, ignored: set[int], length: int) -> bytes:
    return bytes(0 if i in ignored else byte for i, byte in enumerate(raw[:length]))


def _set(msg: Any, path: str, value: Any) -> None:
    *parents, last = path.split('.')
    for name in parents:
        msg = getattr(msg, name)
    setattr(msg, last, value)


def _get(msg: Any, path: str) -> Any:
    for name in path.split('.'):
        msg = getattr(msg, name)
    return msg


@dataclass(frozen=True)
class _Field:
    path: str
    count: int  # doubles; 0: a scalar double
    packer: struct.Struct
    offset: int


class MessageLayout:
    """Where the stamp (``stamp``: a builtin_interfaces/Time field, or None) and the float64
    fields ``fields`` (scalars, or arrays of the template's length) sit in the serialization
    of messages shaped like ``template``.

    ``encode(stamp_ns, *values)`` is the serialization of the template with that stamp and
    those values, as a DDS writer sends it (``serialized``); ``decode(raw)`` gives
    ``(stamp_ns, *values)`` back (arrays as tuples; stamp_ns 0 without a stamp) when every
    other byte of ``raw`` that carries something is the template's, else None (another
    shape: deserialize it).
    ValueError if a field cannot be found at one place.
    """

    def __init__(self, template: Any, fields: Sequence[str],
                 stamp: str | None = 'header.stamp') -> None:
        self.msg_type = type(template)
        probe = deserialize_message(serialize_message(template), self.msg_type)
        markers = {}
        for index, path in enumerate(fields):
            current = _get(template, path)
            count = 0 if isinstance(current, float) else len(current)
            values = [_marker(10 * index + i) for i in range(max(count, 1))]
            markers[path] = (count, values)
            _set(probe, path, values[0] if count == 0 else values)
        if stamp is not None:
            marked_stamp = _get(probe, stamp)
            marked_stamp.sec, marked_stamp.nanosec = _STAMP_MARKER
        marked = serialize_message(probe)
        order = '<' if marked[1] == 1 else '>'  # CDR_LE or CDR_BE encapsulation
        self._stamp: struct.Struct | None = None
        self._stamp_offset = 0
        if stamp is not None:
            self._stamp = struct.Struct(order + 'iI')
            self._stamp_offset = self._find(marked, self._stamp.pack(*_STAMP_MARKER), stamp)
        self._fields: list[_Field] = []
        for path, (count, values) in markers.items():
            packer = struct.Struct(f'{order}{max(count, 1)}d')
            self._fields.append(_Field(path, count, packer,
                                       self._find(marked, packer.pack(*values), path)))
        ignored, length = padding(template)
        self.template = _zero_padding(serialize_message(template), ignored, length)
        if deserialize_message(self.template, self.msg_type) != template:
            raise ValueError(f'{self.msg_type.__name__}: its padding is not where the CDR walk '
                             'put it')
        variable: set[int] = set()
        for offset, size in ([(self._stamp_offset, self._stamp.size)] if self._stamp else []
                             ) + [(f.offset, f.packer.size) for f in self._fields]:
            if offset + size > length:
                raise ValueError(f'{self.msg_type.__name__}: a field lies past its end')
            variable.update(range(offset, offset + size))
        self._fixed: list[tuple[int, int]] = []  # (start, end): bytes equal in every message
        start = None
        for i in range(length + 1):
            fixed = i < length and i not in variable and i not in ignored
            if fixed and start is None:
                start = i
            elif not fixed and start is not None:
                self._fixed.append((start, i))
                start = None

    @staticmethod
    def _find(serialized: bytes, pattern: bytes, path: str) -> int:
        offset = serialized.find(pattern)
        if offset < 0 or serialized.find(pattern, offset + 1) >= 0:
            raise ValueError(f'{path}: not found at one place in the serialization')
        return offset

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(f.path for f in self._fields)

    def encode(self, stamp_ns: int, *values: Any) -> bytes:
        """The serialized message with ``stamp_ns`` (ns; ignored without a stamp) and
        ``values`` (one per field)."""
        buffer = bytearray(self.template)
        if self._stamp:
            self._stamp.pack_into(buffer, self._stamp_offset, *divmod(stamp_ns, _NS_PER_S))
        for field, value in zip(self._fields, values, strict=True):
            if field.count:
                field.packer.pack_into(buffer, field.offset, *value)
            else:
                field.packer.pack_into(buffer, field.offset, value)
        return bytes(buffer)

    def decode(self, raw: bytes) -> tuple | None:
        """(stamp_ns, *values) of ``raw`` if it has the template's shape, else None."""
        template = self.template
        if len(raw) != len(template):
            return None
        for start, end in self._fixed:
            if raw[start:end] != template[start:end]:
                return None
        stamp_ns = 0
        if self._stamp:
            sec, nanosec = self._stamp.unpack_from(raw, self._stamp_offset)
            stamp_ns = sec * _NS_PER_S + nanosec
        decoded: list[Any] = [stamp_ns]
        for field in self._fields:
            value = field.packer.unpack_from(raw, field.offset)
            decoded.append(value if field.count else value[0])
        return tuple(decoded)


# --- the graph's messages --------------------------------------------------------------------
# One shape per topic, shared by its writer and its readers: a reader's layout is the
# writer's, so the graph's own messages are read at their offsets and any other is not.

def joint_state(joint_names: Sequence[str]) -> MessageLayout:
    """joint_states and the true state: names, then position, velocity and effort."""
    zeros = [0.0] * len(joint_names)
    return MessageLayout(JointState(name=list(joint_names), position=zeros, velocity=zeros,
                                    effort=zeros), ('position', 'velocity', 'effort'))


def joint_command(joint_names: Sequence[str]) -> MessageLayout:
    """joint_commands (command_interface joint_state): names and effort."""
    return MessageLayout(JointState(name=list(joint_names), effort=[0.0] * len(joint_names)),
                         ('effort',))


def array_command(joints: int) -> MessageLayout:
    """effort_controller/commands (float64_multi_array): the efforts, no stamp."""
    return MessageLayout(Float64MultiArray(data=[0.0] * joints), ('data',), stamp=None)


def pose(frame_id: str) -> MessageLayout:
    """setpoint/pose: the tip position in the plane z = 0, identity orientation."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.orientation.w = 1.0
    return MessageLayout(msg, ('pose.position.x', 'pose.position.y'))


def twist(frame_id: str) -> MessageLayout:
    """setpoint/twist: the tip velocity in the plane."""
    msg = TwistStamped()
    msg.header.frame_id = frame_id
    return MessageLayout(msg, ('twist.linear.x', 'twist.linear.y'))


def planar_force(frame_id: str) -> MessageLayout:
    """~/force: the task-space force F in the plane."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    return MessageLayout(msg, ('wrench.force.x', 'wrench.force.y'))


def planar_vector(frame_id: str) -> MessageLayout:
    """~/sliding_surface, ~/tracking_error: a vector in the plane."""
    msg = Vector3Stamped()
    msg.header.frame_id = frame_id
    return MessageLayout(msg, ('vector.x', 'vector.y'))


def clock() -> MessageLayout:
    """/clock: the simulated time."""
    return MessageLayout(Clock(), (), stamp='clock')
