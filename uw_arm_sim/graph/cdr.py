"""The graph's messages as serialized CDR bytes, packed and parsed with struct and numpy.

ROS-free. The bytes that a publisher of rclpy message objects puts on the wire for a
Clock, a JointState and a Float64MultiArray (little-endian plain CDR, XCDR1: a 4-byte
encapsulation header, then each field aligned to its size, 8 for a float64, counted
from after the header; padding zero), written and read without building message
objects: a node publishes the bytes (``Publisher.publish(bytes)``) and reads them from
a raw subscription (``create_subscription(..., raw=True)``), and a recorder stores the
same bytes as before. test/test_cdr.py holds them equal to the wire's and to
``rclpy.serialization.serialize_message``'s (whose buffer runs up to 8 bytes past the
message, Fast DDS's size bound, and whose padding holds whatever the buffer had).

A parsed message is a small read-only view with the fields that
``uw_arm_sim.graph.convert`` reads (``layout.dim[i].label``, ``.size``, ``.stride``,
``layout.data_offset``, ``data``; ``header.stamp.sec``, ``name``, ``position``...), so
the checks of the contract are the same for objects and for bytes. Malformed bytes
raise ValueError.
"""
from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: CDR little-endian, options 0 (what Fast DDS and rclpy write)
HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
#: a Time's two fields by the encapsulation's endianness (byte 1's low bit set: little)
_TIME_BY_ENDIAN = {True: _TIME, False: struct.Struct(">iI")}


def stamp_ns(data: bytes | memoryview) -> int:
    """Stamp (ns) of a CDR message that starts with a builtin_interfaces/Time.

    That is rosgraph_msgs/Clock and every message whose first field is a
    std_msgs/Header (sensor_msgs/JointState): the Time sits right after the
    4-byte encapsulation header, whose low bit of byte 1 gives the endianness.
    """
    if len(data) < 12:
        raise ValueError(f"CDR message of {len(data)} bytes is too short for a stamp")
    sec, nanosec = _TIME_BY_ENDIAN[bool(data[1] & 1)].unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass(frozen=True)
class Time:
    sec: int
    nanosec: int


@dataclass(frozen=True)
class Clock:
    clock: Time


@dataclass(frozen=True)
class Header:
    stamp: Time
    frame_id: str


@dataclass(frozen=True)
class JointState:
    header: Header
    name: list[str]
    position: Array
    velocity: Array
    effort: Array


@dataclass(frozen=True)
class Dimension:
    label: str
    size: int
    stride: int


@dataclass(frozen=True)
class Layout:
    dim: list[Dimension]
    data_offset: int


@dataclass(frozen=True)
class Float64MultiArray:
    layout: Layout
    data: Array


# -- writing ------------------------------------------------------------------------------


#: what padding bytes hold: CDR leaves them unspecified; what a publisher of message
#: objects sends has zeros (rclpy's serialize_message returns what its buffer had).
#: Tests set another byte to find them.
_FILL = b"\x00"


class _Writer:
    """CDR fields appended to a bytearray, aligned from after the header."""

    def __init__(self) -> None:
        self.buf = bytearray(HEADER)

    def align(self, size: int) -> None:
        pad = -(len(self.buf) - 4) % size
        if pad:
            self.buf += _FILL * pad

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += _U32.pack(value)

    def time(self, sec: int, nanosec: int) -> None:
        self.align(4)
        self.buf += _TIME.pack(sec, nanosec)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def doubles(self, values: Any) -> None:
        data = np.ascontiguousarray(values, dtype="<f8").ravel()
        self.u32(data.size)
        if data.size:
            self.align(8)
            self.buf += data.tobytes()

    def finish(self) -> bytes:
        return bytes(self.buf)


def clock(sec: int, nanosec: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return HEADER + _TIME.pack(sec, nanosec)


def joint_state(sec: int, nanosec: int, names: Sequence[str], position: Any, velocity: Any,
                effort: Any, frame_id: str = "") -> bytes:
    """sensor_msgs/JointState."""
    return JointStatePacker(names, frame_id).pack(sec, nanosec, position, velocity, effort)


class JointStatePacker:
    """JointStates of fixed joint names: the names' bytes made once."""

    def __init__(self, names: Sequence[str], frame_id: str = "") -> None:
        w = _Writer()
        w.time(0, 0)
        w.string(frame_id)
        w.u32(len(names))
        for name in names:
            w.string(name)
        self.prefix = bytes(w.buf)

    def pack(self, sec: int, nanosec: int, position: Any, velocity: Any, effort: Any) -> bytes:
        w = _Writer()
        w.buf = bytearray(self.prefix)
        w.buf[4:12] = _TIME.pack(sec, nanosec)
        for values in (position, velocity, effort):
            w.doubles(values)
        return w.finish()


class JointStateReader:
    """The stamp, positions and velocities of JointStates in one layout, read without
    parsing it: ``read(raw)`` is (stamp, position, velocity) of bytes laid out as
    ``JointStatePacker(names)`` writes them with len(names) positions, velocities and
    efforts (any stamp, any values), and None for any other bytes: the caller then
    parses them in full (:func:`parse_joint_state`), which gives the same or names what
    is wrong."""

    def __init__(self, names: Sequence[str]) -> None:
        n = self.n = len(names)
        w = _Writer()
        w.buf = bytearray(JointStatePacker(names).prefix)
        self.offsets = []
        for _ in range(3):  # position, velocity, effort, as _Writer.doubles lays them out
            w.u32(n)
            if n:
                w.align(8)
            self.offsets.append(len(w.buf))
            w.buf += bytes(8 * n)
        self.size = len(w.buf)
        #: doubles from the first position to the last velocity (count and padding between)
        self.span = (self.offsets[1] - self.offsets[0]) // 8 + n
        #: (start, the bytes there) of what every such message holds: all but stamp and data
        starts = [12, self.offsets[0] + 8 * n, self.offsets[1] + 8 * n]
        self.fixed = [(a, bytes(w.buf[a:b])) for a, b in zip(starts, self.offsets, strict=True)]

    def read(self, raw: bytes) -> tuple[Time, Array, Array] | None:
        if not isinstance(raw, (bytes, bytearray)) or len(raw) != self.size \
                or not raw.startswith(HEADER):
            return None
        for start, fixed in self.fixed:
            if not raw.startswith(fixed, start):
                return None
        sec, nanosec = _TIME.unpack_from(raw, 4)
        # both at once: the velocities follow the positions after their count (and padding)
        both = np.frombuffer(raw, dtype="<f8", count=self.span, offset=self.offsets[0])
        return Time(sec, nanosec), both[:self.n].copy(), both[self.span - self.n:].copy()


class MultiArrayPacker:
    """Float64MultiArrays of one layout (dims of (label, size, stride), data_offset 0):
    the layout's bytes made once, then only the data per message."""

    def __init__(self, dims: Sequence[tuple[str, int, int]], data_offset: int = 0) -> None:
        w = _Writer()
        w.u32(len(dims))
        for label, size, stride in dims:
            w.string(label)
            w.u32(size)
            w.u32(stride)
        w.u32(data_offset)
        self.prefix = bytes(w.buf)
        #: the padding before the data: the count ends 4 after the prefix's length
        self.pad = _FILL * (-(len(self.prefix) - 4 + 4) % 8)

    def pack(self, data: Any) -> bytes:
        flat = np.ascontiguousarray(data, dtype="<f8").ravel()
        if not flat.size:
            return self.prefix + _U32.pack(0)
        return self.prefix + _U32.pack(flat.size) + self.pad + flat.tobytes()


class MultiArrayReader:
    """The data of Float64MultiArrays in one layout, read without parsing the layout.

    ``data(raw)`` is the float64 data of bytes that are exactly what ``packer`` writes
    for ``count`` values (the layout's bytes compared, then the data taken at its
    offset), and None for any other bytes, well-formed or not: the caller then parses
    them in full (:func:`parse_multiarray`), which gives the same data or names what is
    wrong. A node's hot path reads its peers' messages, all in the layout it expects.
    """

    def __init__(self, packer: MultiArrayPacker, count: int) -> None:
        self.head = packer.prefix + _U32.pack(count) + (packer.pad if count else b"")
        self.count = count
        self.size = len(self.head) + 8 * count

    def data(self, raw: bytes) -> Array | None:
        if not isinstance(raw, (bytes, bytearray)) or len(raw) != self.size \
                or not raw.startswith(self.head):
            return None
        return np.frombuffer(raw, dtype="<f8", count=self.count,
                             offset=len(self.head)).astype(np.float64)


def points_packer(n_points: int) -> MultiArrayPacker:
    """The points layout of (P, 3) (uw_arm_sim.graph.convert.multiarray_from_points)."""
    from uw_arm_sim.graph.convert import AXIS_LABEL, POINT_LABEL

    return MultiArrayPacker([(POINT_LABEL, n_points, 3 * n_points), (AXIS_LABEL, 3, 3)])


def vector_packer(label: str) -> MultiArrayPacker:
    """The vector layout of the entries ``label`` names (convert.multiarray_from_vector)."""
    n = len(label.split(","))
    return MultiArrayPacker([(label, n, n)])


def multiarray(dims: Sequence[tuple[str, int, int]], data: Any, data_offset: int = 0) -> bytes:
    """std_msgs/Float64MultiArray."""
    return MultiArrayPacker(dims, data_offset).pack(data)


# -- reading ------------------------------------------------------------------------------


class _Reader:
    def __init__(self, data: bytes | bytearray | memoryview) -> None:
        self.data = memoryview(data).cast("B")
        if len(self.data) < 4 or bytes(self.data[:2]) != HEADER[:2]:
            raise ValueError("not little-endian CDR (encapsulation header "
                             f"{bytes(self.data[:4]).hex() or 'missing'})")
        self.pos = 4

    def align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def need(self, size: int) -> None:
        if self.pos + size > len(self.data):
            raise ValueError(f"truncated message: {size} bytes needed at {self.pos}, "
                             f"{len(self.data)} in all")

    def u32(self) -> int:
        self.align(4)
        self.need(4)
        (value,) = _U32.unpack_from(self.data, self.pos)
        self.pos += 4
        return int(value)

    def time(self) -> Time:
        self.align(4)
        self.need(8)
        sec, nanosec = _TIME.unpack_from(self.data, self.pos)
        self.pos += 8
        return Time(int(sec), int(nanosec))

    def string(self) -> str:
        size = self.u32()
        self.need(size)
        raw = bytes(self.data[self.pos:self.pos + size])
        self.pos += size
        if not raw or raw[-1] != 0:
            raise ValueError("a string without its terminating NUL")
        try:
            return raw[:-1].decode()
        except UnicodeDecodeError as err:
            raise ValueError(f"a string that is not UTF-8: {err}") from None

    def count(self, item_size: int) -> int:
        n = self.u32()
        if n * item_size > len(self.data) - self.pos:
            raise ValueError(f"a sequence of {n} items longer than the message")
        return n

    def doubles(self) -> Array:
        n = self.count(8)
        if n:
            self.align(8)
            self.need(8 * n)
        out = np.frombuffer(self.data, dtype="<f8", count=n, offset=self.pos).astype(np.float64)
        self.pos += 8 * n
        return out


def parse_clock(data: bytes) -> Clock:
    """rosgraph_msgs/Clock of its serialized bytes."""
    return Clock(_Reader(data).time())


def parse_joint_state(data: bytes) -> JointState:
    """sensor_msgs/JointState of its serialized bytes."""
    r = _Reader(data)
    header = Header(r.time(), r.string())
    names = [r.string() for _ in range(r.count(5))]
    return JointState(header, names, r.doubles(), r.doubles(), r.doubles())


def parse_multiarray(data: bytes) -> Float64MultiArray:
    """std_msgs/Float64MultiArray of its serialized bytes."""
    r = _Reader(data)
    dims = []
    for _ in range(r.count(13)):  # a dim is at least a 5-byte string and two uint32
        label = r.string()
        dims.append(Dimension(label, r.u32(), r.u32()))
    offset = r.u32()
    return Float64MultiArray(Layout(dims, offset), r.doubles())


def parameter_event_node(data: bytes) -> str:
    """The node (fully qualified name) of a serialized rcl_interfaces/ParameterEvent."""
    r = _Reader(data)
    r.time()
    return r.string()
