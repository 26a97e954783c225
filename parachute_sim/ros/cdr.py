"""Fast CDR serialization of the node's fixed-layout state messages.

rclpy's ``serialize_message`` converts a Python message to C and serializes it, about 20 µs per
message; the node publishes six messages per tick, up to 10,000 ticks per second. The layouts of
these messages are fixed once the frame_id is known, so each is one precompiled ``struct.Struct``.
The bytes are identical to rclpy's (XCDR1, little endian, encapsulation header 00 01 00 00):
``test/test_cdr.py`` checks that against ``rclpy.serialization.serialize_message``.
"""

from __future__ import annotations

import struct

ENCAPSULATION = b"\x00\x01\x00\x00"       # CDR_LE, options 0


class _Layout:
    """Build a struct format for a CDR body, tracking alignment from the body start."""

    def __init__(self):
        self.fmt = ["<4s"]
        self.offset = 0
        self.padding: list[int] = []          # byte positions (in the message) of padding

    def align(self, n: int) -> None:
        pad = (-self.offset) % n
        if pad:
            self.fmt.append(f"{pad}x")
            self.padding += [4 + self.offset + k for k in range(pad)]
            self.offset += pad

    def prim(self, code: str, count: int = 1) -> None:
        size = struct.calcsize("<" + code)
        self.align(size)
        self.fmt.append(f"{count}{code}" if count > 1 else code)
        self.offset += size * count

    def const_string(self, text: str) -> bytes:
        """A string whose value is fixed: length field and bytes become part of the format."""
        data = text.encode("utf-8") + b"\x00"
        self.prim("I")                       # length including the terminating NUL
        self.fmt.append(f"{len(data)}s")
        self.offset += len(data)
        return data

    def compile(self) -> struct.Struct:
        return struct.Struct("".join(self.fmt))


def _header(layout: _Layout, frame_id: str) -> bytes:
    layout.prim("i")                          # stamp.sec
    layout.prim("I")                          # stamp.nanosec
    return layout.const_string(frame_id)


def padding_positions(type_name: str, data: bytes) -> set[int]:
    """Positions of alignment padding in ``data`` of a message of ``type_name`` (for tests: Fast
    CDR leaves padding uninitialised, so only the other bytes are comparable)."""
    if type_name in ("PoseStamped", "TwistStamped", "Vector3Stamped"):
        frame_len = struct.unpack_from("<I", data, 12)[0]
        layout = _Layout()
        _header(layout, "x" * (frame_len - 1))
        layout.prim("d", {"PoseStamped": 7, "TwistStamped": 6, "Vector3Stamped": 3}[type_name])
        return set(layout.padding)
    if type_name == "Float64MultiArray":
        label_len = struct.unpack_from("<I", data, 8)[0]
        return set(Float64MultiArraySerializer("x" * (label_len - 1), 1).padding)
    return set()


class StampedSerializer:
    """geometry_msgs/PoseStamped (7 doubles), TwistStamped (6) or Vector3Stamped (3) with a fixed
    frame_id."""

    def __init__(self, frame_id: str, n_doubles: int):
        layout = _Layout()
        self._frame = _header(layout, frame_id)
        self._frame_len = len(self._frame)
        layout.prim("d", n_doubles)
        self._struct = layout.compile()

    def __call__(self, sec: int, nanosec: int, *values: float) -> bytes:
        return self._struct.pack(ENCAPSULATION, sec, nanosec, self._frame_len, self._frame, *values)


def vector3_stamped(frame_id: str) -> StampedSerializer:
    """Serializer (sec, nanosec, x, y, z) -> bytes of a Vector3Stamped."""
    return StampedSerializer(frame_id, 3)


def pose_stamped(frame_id: str) -> StampedSerializer:
    """Serializer (sec, nanosec, px, py, pz, qx, qy, qz, qw) -> bytes of a PoseStamped."""
    return StampedSerializer(frame_id, 7)


def twist_stamped(frame_id: str) -> StampedSerializer:
    """Serializer (sec, nanosec, lx, ly, lz, ax, ay, az) -> bytes of a TwistStamped."""
    return StampedSerializer(frame_id, 6)


class Float64MultiArraySerializer:
    """std_msgs/Float64MultiArray with one fixed dimension (label, size, stride) of n doubles."""

    def __init__(self, label: str, n: int):
        layout = _Layout()
        layout.prim("I")                      # layout.dim: sequence length (1)
        self._label = layout.const_string(label)
        layout.prim("I")                      # size
        layout.prim("I")                      # stride
        layout.prim("I")                      # data_offset
        layout.prim("I")                      # data: sequence length
        layout.prim("d", n)
        self.padding = layout.padding
        self._struct = layout.compile()
        self._prefix = (ENCAPSULATION, 1, len(self._label), self._label, n, n, 0, n)
        self.n = n

    def __call__(self, values) -> bytes:
        return self._struct.pack(*self._prefix, *values)


_CLOCK = struct.Struct("<4siI")


def clock(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return _CLOCK.pack(ENCAPSULATION, sec, nanosec)


_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _put_string(body: bytearray, text: str) -> None:
    data = text.encode("utf-8")
    body += b"\x00" * ((-len(body)) % 4)
    body += _U32.pack(len(data) + 1)
    body += data
    body += b"\x00"


def diagnostic_status_body(body: bytearray, level: int, name: str, message: str,
                           hardware_id: str, values) -> None:
    """Append one diagnostic_msgs/DiagnosticStatus to a CDR body (``values``: (key, value) str)."""
    body += bytes((level,))
    _put_string(body, name)
    _put_string(body, message)
    _put_string(body, hardware_id)
    body += b"\x00" * ((-len(body)) % 4)
    body += _U32.pack(len(values))
    for key, value in values:
        _put_string(body, key)
        _put_string(body, value)


def diagnostic_array(sec: int, nanosec: int, level: int, name: str, message: str,
                     hardware_id: str, values) -> bytes:
    """diagnostic_msgs/DiagnosticArray with one status (frame_id empty)."""
    body = bytearray(_STAMP.pack(sec, nanosec))
    _put_string(body, "")
    body += b"\x00" * ((-len(body)) % 4)
    body += _U32.pack(1)
    diagnostic_status_body(body, level, name, message, hardware_id, values)
    return ENCAPSULATION + bytes(body)


def diagnostic_status(level: int, name: str, message: str, hardware_id: str, values) -> bytes:
    """diagnostic_msgs/DiagnosticStatus (the ~/events message)."""
    body = bytearray()
    diagnostic_status_body(body, level, name, message, hardware_id, values)
    return ENCAPSULATION + bytes(body)
