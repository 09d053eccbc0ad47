"""uw_arm_sim.graph.cdr makes rclpy's bytes and reads them back (byte for byte).

Against rclpy.serialization.serialize_message / deserialize_message for the graph's
three message types, the layouts of the contract and odd ones (empty data, no dims,
odd label lengths that move the alignment, negative seconds), and malformed bytes.

Against serialize_message: byte for byte but for CDR's padding, whose content is
unspecified (serialize_message leaves what its buffer held, measured: stray bytes;
cdr writes zeros) and for its buffer's tail past the message (Fast DDS's size bound
aligns an empty float64 sequence to 8 too; measured 4 to 12 bytes). The padding is
found by making each message twice with two fill bytes. Over DDS: exactly the bytes
that a publisher of message objects sends (zero padding, no tail).
"""
from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from numpy.testing import assert_array_equal
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from uw_arm_sim.graph import cdr, convert


def same_bytes(make, want: bytes) -> None:
    """make() equals want but at padding (the bytes that follow cdr._FILL) and want's
    tail past the message (at most 4 bytes per float64 sequence)."""
    original = cdr._FILL
    try:
        cdr._FILL = b"\x00"
        zeros = make()
        cdr._FILL = b"\xa5"
        other = make()
    finally:
        cdr._FILL = original
    assert len(zeros) == len(other) and len(zeros) <= len(want) <= len(zeros) + 12, \
        (len(zeros), len(want))
    assert (len(want) - 4) % 8 == 0 or len(want) == len(zeros)  # the tail ends 8-aligned
    data = [i for i in range(len(zeros)) if zeros[i] == other[i]]
    assert [zeros[i] for i in data] == [want[i] for i in data], (zeros.hex(), want.hex())


def rclpy_multiarray(dims, data, offset=0) -> Float64MultiArray:
    return Float64MultiArray(
        layout=MultiArrayLayout(dim=[MultiArrayDimension(label=lab, size=s, stride=st)
                                     for lab, s, st in dims], data_offset=offset),
        data=[float(v) for v in np.ravel(data)])


DIMS = [
    [],
    [("a1,a2,a3,b1,b2", 5, 5)],
    [("joint1,joint2", 2, 2)],
    [("x", 1, 1)],
    [("ab", 2, 2)],
    [("abc", 3, 3)],
    [(convert.POINT_LABEL, 15, 45), (convert.AXIS_LABEL, 3, 3)],
    [("", 0, 0)],
]


@pytest.mark.parametrize("dims", DIMS, ids=lambda d: "|".join(x[0] for x in d) or "none")
@pytest.mark.parametrize("size", [0, 1, 2, 5, 45])
def test_multiarray_bytes_are_rclpys(dims, size):
    data = np.random.default_rng(size).normal(size=size)
    want = serialize_message(rclpy_multiarray(dims, data, offset=size % 3))
    same_bytes(lambda: cdr.multiarray(dims, data, data_offset=size % 3), want)
    got = cdr.parse_multiarray(want)
    back = deserialize_message(want, Float64MultiArray)
    assert [(d.label, d.size, d.stride) for d in got.layout.dim] == \
        [(d.label, d.size, d.stride) for d in back.layout.dim]
    assert got.layout.data_offset == back.layout.data_offset
    assert_array_equal(got.data, np.array(back.data))


def test_the_contracts_layouts_are_convert_s():
    points = np.random.default_rng(1).normal(size=(15, 3))
    same_bytes(lambda: cdr.points_packer(15).pack(points), serialize_message(
        convert.multiarray_from_points(points, Float64MultiArray)))
    vec = np.arange(5.0)
    label = convert.ESTIMATES_LABEL
    same_bytes(lambda: cdr.vector_packer(label).pack(vec), serialize_message(
        convert.multiarray_from_vector(vec, label, Float64MultiArray)))
    # and convert reads the parsed views as it reads messages
    assert_array_equal(convert.points_from_multiarray(
        cdr.parse_multiarray(cdr.points_packer(15).pack(points))), points)
    assert_array_equal(convert.vector_from_multiarray(
        cdr.parse_multiarray(cdr.vector_packer(label).pack(vec)), 5, label), vec)


@pytest.mark.parametrize("names", [[], ["joint1", "joint2"], ["j", "joint22", "abc"]])
@pytest.mark.parametrize("frame_id", ["", "base", "abcd"])
@pytest.mark.parametrize("stamp", [(0, 0), (3, 999_999_999), (-2, 5)])
def test_joint_state_bytes_are_rclpys(names, frame_id, stamp):
    rng = np.random.default_rng(len(names))
    n = len(names)
    q, dq = rng.normal(size=n), rng.normal(size=n)
    effort = rng.normal(size=n) if frame_id else np.zeros(0)
    msg = JointState(name=list(names), position=q.tolist(), velocity=dq.tolist(),
                     effort=effort.tolist())
    msg.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    msg.header.frame_id = frame_id
    want = serialize_message(msg)
    same_bytes(lambda: cdr.joint_state(*stamp, names, q, dq, effort, frame_id), want)
    assert deserialize_message(cdr.joint_state(*stamp, names, q, dq, effort, frame_id),
                               JointState) == msg
    got = cdr.parse_joint_state(want)
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == stamp
    assert got.header.frame_id == frame_id and got.name == list(names)
    for a, b in ((got.position, q), (got.velocity, dq), (got.effort, effort)):
        assert_array_equal(a, b)
    assert convert.ns_from_stamp(got.header.stamp) == stamp[0] * 10**9 + stamp[1]


@pytest.mark.parametrize("stamp", [(0, 0), (12, 345_000_000), (-1, 1)])
def test_clock_bytes_are_rclpys(stamp):
    want = serialize_message(Clock(clock=Time(sec=stamp[0], nanosec=stamp[1])))
    assert cdr.clock(*stamp) == want  # no padding in a Clock
    got = cdr.parse_clock(want)
    assert (got.clock.sec, got.clock.nanosec) == stamp


def test_a_packer_serves_many_messages():
    packer = cdr.JointStatePacker(["joint1", "joint2"])
    for k in range(3):
        q = np.array([k, -k], dtype=float)
        msg = JointState(name=["joint1", "joint2"], position=q.tolist(),
                         velocity=(2 * q).tolist(), effort=[])
        msg.header.stamp = Time(sec=k, nanosec=k)
        assert deserialize_message(packer.pack(k, k, q, 2 * q, np.zeros(0)), JointState) == msg
        same_bytes(lambda k=k, q=q: cdr.JointStatePacker(["joint1", "joint2"]).pack(
            k, k, q, 2 * q, np.zeros(0)), serialize_message(msg))


@pytest.mark.parametrize("parse", [cdr.parse_clock, cdr.parse_joint_state,
                                   cdr.parse_multiarray])
def test_malformed_bytes_raise_value_error(parse):
    good = {cdr.parse_clock: cdr.clock(1, 2),
            cdr.parse_joint_state: cdr.joint_state(1, 2, ["joint1"], [1.0], [2.0], [3.0]),
            cdr.parse_multiarray: cdr.multiarray([("a", 1, 1)], [1.0])}[parse]
    bad = [b"", b"\x00", b"\x01\x00\x00\x00" + good[4:], good[:-3]]
    if parse is not cdr.parse_clock:  # a sequence longer than the message
        at = 12 if parse is cdr.parse_joint_state else 4  # frame_id's length, the dims'
        bad.append(good[:at] + b"\xff\xff\xff\x7f" + good[at + 4:])
    for data in bad:
        with pytest.raises(ValueError):
            parse(data)


def variants(good: bytes, rng: np.random.Generator) -> list[bytes]:
    """``good`` with each byte changed in turn, cut short, lengthened, and 50 random
    byte strings of its length: the layouts a reader must not take for its own."""
    out = [good[:i] + bytes([good[i] ^ 0x5A]) + good[i + 1:] for i in range(len(good))]
    out += [good[:-1], good[:-8], good + b"\x00", good + bytes(8), bytearray(good)]
    out += [rng.integers(0, 256, len(good), dtype=np.uint8).tobytes() for _ in range(50)]
    return out


@pytest.mark.parametrize("dims, count", [
    ([(convert.POINT_LABEL, 3, 9), (convert.AXIS_LABEL, 3, 3)], 9),
    ([(convert.effort_label(2), 2, 2)], 2),
    ([(convert.effort_label(3), 3, 3)], 3),  # its prefix is 4-byte, not 8-byte, aligned
    ([("empty", 0, 0)], 0),
])
def test_a_multiarray_reader_reads_its_layout_alone_and_as_the_parser_does(dims, count):
    """Whatever bytes it takes, the reader gives the full parse's data, and only for
    bytes whose full parse is its layout; anything else is left to the parser."""
    rng = np.random.default_rng(14)
    packer = cdr.MultiArrayPacker(dims)
    reader = cdr.MultiArrayReader(packer, count)
    good = packer.pack(rng.normal(size=count))
    assert_array_equal(reader.data(good), cdr.parse_multiarray(good).data)
    taken = 0
    for raw in variants(good, rng):
        data = reader.data(raw)
        if data is None:
            continue
        taken += 1
        msg = cdr.parse_multiarray(raw)  # the same bytes in full: its layout, its data
        assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == dims
        assert msg.layout.data_offset == 0
        assert_array_equal(data, msg.data)
        assert data.dtype == np.float64 and data.flags.writeable
    # only the data bytes may change (a byte changed within a double, the bytearray)
    assert taken == 8 * count + 1


@pytest.mark.parametrize("names", [["joint1", "joint2"], ["joint1", "joint2", "joint3"],
                                   ["j"]])
def test_a_joint_state_reader_reads_its_layout_alone_and_as_the_parser_does(names):
    rng = np.random.default_rng(14)
    n = len(names)
    reader = cdr.JointStateReader(names)
    good = cdr.JointStatePacker(names).pack(12, 345, *rng.normal(size=(3, n)))
    taken = 0
    for raw in [good, *variants(good, rng)]:
        read = reader.read(raw)
        if read is None:
            continue
        taken += 1
        msg = cdr.parse_joint_state(raw)
        assert msg.name == names and msg.header.frame_id == "" and msg.effort.size == n
        stamp, position, velocity = read
        assert stamp == msg.header.stamp
        assert_array_equal(position, msg.position)
        assert_array_equal(velocity, msg.velocity)
    # the good bytes, the stamp's 8 and the data's 3 n x 8 bytes changed, the bytearray
    assert taken == 1 + 8 + 24 * n + 1


def test_the_bytes_are_what_a_publisher_of_messages_sends(context):
    """Over DDS (a raw subscription of the node's own publishers): exactly, padding
    and length too, so a recorder stores the bytes it stored before."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node("cdr_wire", context=context)
    got: dict[str, list[bytes]] = {"js": [], "fa": [], "clock": []}
    cases = {
        "js": (JointState, [JointState(name=["a"], position=[], velocity=[1.5], effort=[]),
                            JointState(name=["joint1", "joint2"], position=[1.0, 2.0],
                                       velocity=[3.0, 4.0], effort=[5.0, 6.0])],
               [cdr.joint_state(0, 0, ["a"], [], [1.5], []),
                cdr.joint_state(0, 0, ["joint1", "joint2"], [1.0, 2.0], [3.0, 4.0],
                                [5.0, 6.0])]),
        "fa": (Float64MultiArray, [Float64MultiArray(), rclpy_multiarray(
            [("abc", 3, 3)], [1.0, 2.0, 3.0])],
               [cdr.multiarray([], []), cdr.multiarray([("abc", 3, 3)], [1.0, 2.0, 3.0])]),
        "clock": (Clock, [Clock(clock=Time(sec=7, nanosec=8))], [cdr.clock(7, 8)]),
    }
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        pubs = {}
        for key, (cls, _, _) in cases.items():
            node.create_subscription(cls, f"/cdr_wire_{key}",
                                     lambda data, key=key: got[key].append(data), 10, raw=True)
            pubs[key] = node.create_publisher(cls, f"/cdr_wire_{key}", 10)
        deadline = time.monotonic() + 10.0
        while any(p.get_subscription_count() < 1 for p in pubs.values()):
            assert time.monotonic() < deadline
            executor.spin_once(timeout_sec=0.05)
        for key, (_, msgs, _) in cases.items():
            for msg in msgs:
                pubs[key].publish(msg)
        while any(len(got[k]) < len(cases[k][1]) for k in cases):
            assert time.monotonic() < deadline
            executor.spin_once(timeout_sec=0.05)
        for key, (_, _, want) in cases.items():
            assert got[key] == want, key
    finally:
        executor.shutdown()
        node.destroy_node()
