"""Message <-> numpy conversion for the graph's messages (msg_defs/CONTRACT.md).

Pure functions, no ROS import: they take the message *class* and build or read
objects by duck typing, so the same code serves the nodes (rclpy message
classes) and the bag tools (rosbags dataclasses).

Layouts of std_msgs/Float64MultiArray on the graph:

- points (P, 3), row-major: two dims ``point`` (size P, stride 3P) and
  ``axis`` (size 3, stride 3), data_offset 0.
- vectors (n,): one dim whose label names the entries in order, comma
  separated (``"a1,a2,a3,b1,b2"``), size n, stride n, data_offset 0. A layout
  with no dims (what ``ros2 topic pub`` and ros2_control's forward command
  controllers send) is accepted on reading.
"""

from __future__ import annotations

import array
import importlib
import sys
from typing import Any

import numpy as np

from uw_arm_sim.graph import topics

POINT_LABEL = "point"
AXIS_LABEL = "axis"
#: Label of the single dim of /controller/estimates and /plant/actual_parameters.
ESTIMATES_LABEL = ",".join(topics.ESTIMATE_LABELS)
#: Label of the single dim of /arm/effort_commands.
EFFORT_LABEL = ",".join(topics.JOINT_NAMES)


def label(names: Any) -> str:
    """The vector layout's label of entries ``names``: comma separated, no spaces."""
    names = tuple(names)
    bad = [n for n in names if not n or "," in n or " " in n]
    if bad:
        raise ValueError(f"entry names must be non-empty, without commas or spaces: {bad}")
    return ",".join(names)


def effort_label(n: int, names: tuple[str, ...] | None = None) -> str:
    """Label of /arm/effort_commands for an n-joint arm: its joints' ``names``, by
    default joint1..jointn (EFFORT_LABEL for 2)."""
    return label(names if names is not None else topics.joint_names(n))


def vector_label(msg: Any) -> str:
    """The label of a vector Float64MultiArray's dim ("" for a layout with no dims)."""
    dims = list(msg.layout.dim)
    return str(dims[0].label) if len(dims) == 1 else ""

_NS_PER_S = 1_000_000_000


def message_class(msgtype: str) -> type:
    """The rclpy class of a ROS message type, 'pkg/msg/Name' (or 'pkg/Name', as a
    rosidl class names its fields' types); ValueError if it is not installed here."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    try:
        package, kind, name = parts
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"message type {msgtype!r} is not installed here") from None


def _is_rclpy(msg_cls: Any) -> bool:
    # rosidl-generated Python classes describe their fields in this attribute;
    # rosbags dataclasses do not have it.
    return hasattr(msg_cls, "_fields_and_field_types")


def _field_class(msg_cls: Any, field: str) -> Any:
    """The class of a nested (or sequence-of-nested) message field."""
    if _is_rclpy(msg_cls):
        # e.g. 'std_msgs/MultiArrayLayout' or 'sequence<std_msgs/MultiArrayDimension>'
        spec = msg_cls._fields_and_field_types[field]
        return message_class(spec.removeprefix("sequence<").removesuffix(">"))
    # rosbags: annotations are names defined in the module that made the class,
    # e.g. 'std_msgs__msg__MultiArrayLayout' or 'list[std_msgs__msg__...]'.
    spec = msg_cls.__dataclass_fields__[field].type
    spec = spec.removeprefix("list[").removesuffix("]")
    return getattr(sys.modules[msg_cls.__module__], spec)


def float_sequence(values: Any, msg_cls: Any) -> Any:
    """A float64 sequence in the container that ``msg_cls``'s fields take."""
    flat = np.array(values, dtype=np.float64).ravel()
    if _is_rclpy(msg_cls):
        out = array.array("d")
        out.frombytes(flat.tobytes())
        return out
    return flat


def _multiarray(msg_cls: Any, data: np.ndarray, dims: list[tuple[str, int, int]]) -> Any:
    layout_cls = _field_class(msg_cls, "layout")
    dim_cls = _field_class(layout_cls, "dim")
    layout = layout_cls(
        dim=[dim_cls(label=label, size=size, stride=stride) for label, size, stride in dims],
        data_offset=0,
    )
    return msg_cls(layout=layout, data=float_sequence(data, msg_cls))


def multiarray_from_points(points: Any, msg_cls: Any) -> Any:
    """Float64MultiArray with dims (point, axis) holding ``points`` of shape (P, 3)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (P, 3), got {pts.shape}")
    n = pts.shape[0]
    return _multiarray(msg_cls, pts, [(POINT_LABEL, n, 3 * n), (AXIS_LABEL, 3, 3)])


def _data(msg: Any) -> np.ndarray:
    return np.array(msg.data, dtype=np.float64)


def points_from_multiarray(msg: Any) -> np.ndarray:
    """The (P, 3) array of a (point, axis) Float64MultiArray; ValueError if malformed."""
    data = _data(msg)
    dims = list(msg.layout.dim)
    if len(dims) != 2:
        raise ValueError(f"points layout needs 2 dims (point, axis), got {len(dims)}")
    point, axis = dims
    labels = (point.label, axis.label)
    if labels != (POINT_LABEL, AXIS_LABEL):
        raise ValueError(f"points layout labels must be ('point', 'axis'), got {labels}")
    if axis.size != 3 or axis.stride != 3:
        raise ValueError(
            f"points layout 'axis' dim must have size 3, stride 3; "
            f"got size {axis.size}, stride {axis.stride}"
        )
    if point.stride != 3 * point.size:
        raise ValueError(
            f"points layout 'point' dim stride must be 3 * size = {3 * point.size}, "
            f"got {point.stride}"
        )
    _check_offset_and_length(msg, data, 3 * point.size)
    return data.reshape(point.size, 3)


def multiarray_from_vector(vec: Any, label: str, msg_cls: Any) -> Any:
    """Float64MultiArray with one dim (label, n, n) holding the 1-D ``vec``."""
    v = np.asarray(vec, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"vector must be 1-D, got shape {v.shape}")
    names = label.split(",")
    if len(names) != v.size:
        raise ValueError(f"label {label!r} names {len(names)} entries, vector has {v.size}")
    return _multiarray(msg_cls, v, [(label, v.size, v.size)])


def vector_from_multiarray(
    msg: Any, expected_len: int | None = None, label: str | None = None
) -> np.ndarray:
    """The 1-D array of a vector Float64MultiArray; ValueError if malformed.

    ``expected_len`` and ``label``, when given, are checked too (an empty label
    names nothing and passes). A layout with no dims is taken as a plain vector.
    """
    data = _data(msg)
    dims = list(msg.layout.dim)
    if len(dims) > 1:
        raise ValueError(f"vector layout needs 1 dim (or none), got {len(dims)}")
    if dims:
        (dim,) = dims
        if dim.stride != dim.size:
            raise ValueError(
                f"vector layout dim {dim.label!r}: stride {dim.stride} != size {dim.size}"
            )
        if label is not None and dim.label not in ("", label):
            raise ValueError(f"vector layout label must be {label!r}, got {dim.label!r}")
        _check_offset_and_length(msg, data, dim.size)
    elif msg.layout.data_offset != 0:
        raise ValueError(f"data_offset must be 0, got {msg.layout.data_offset}")
    if expected_len is not None and data.size != expected_len:
        raise ValueError(f"vector must have {expected_len} entries, got {data.size}")
    return data


def _check_offset_and_length(msg: Any, data: np.ndarray, size: int) -> None:
    if msg.layout.data_offset != 0:
        raise ValueError(f"data_offset must be 0, got {msg.layout.data_offset}")
    if data.size != size:
        raise ValueError(f"layout describes {size} values, data has {data.size}")


def stamp_from_ns(ns: int, time_cls: Any) -> Any:
    """builtin_interfaces/Time of an integer nanosecond count (nanosec in [0, 1e9))."""
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    return time_cls(sec=sec, nanosec=nanosec)


def ns_from_stamp(stamp: Any) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)
