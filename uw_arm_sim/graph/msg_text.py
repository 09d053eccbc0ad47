"""ROS messages as the text ``ros2 topic echo`` prints (YAML, or one CSV line), ROS-free.

rosidl_runtime_py's ``message_to_yaml`` / ``message_to_csv`` when it is installed;
otherwise the equivalents below, which follow its rules: fields in definition order,
arrays and strings longer than ``truncate_length`` cut with ``'...'``, block style
YAML of unbounded width. Messages are read by duck typing
(``get_fields_and_field_types``), so no ROS import is needed here.
"""

from __future__ import annotations

import array
import sys
from collections import OrderedDict
from typing import Any

import numpy as np
import yaml

#: ros2 topic echo's default for --truncate-length.
DEFAULT_TRUNCATE_LENGTH = 128

_SEQUENCES = (list, tuple, array.array, np.ndarray)


class _Dumper(yaml.Dumper):
    """yaml.Dumper that writes an OrderedDict as a plain mapping, in order."""


def _represent_ordereddict(dumper: yaml.Dumper, data: OrderedDict) -> yaml.MappingNode:
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.MappingNode("tag:yaml.org,2002:map", items)


_Dumper.add_representer(OrderedDict, _represent_ordereddict)


def _fields(msg: Any) -> list[str]:
    return list(msg.get_fields_and_field_types())


def _convert(value: Any, truncate_length: int | None) -> Any:
    if isinstance(value, bytes):
        cut = value if truncate_length is None else value[:truncate_length]
        text = "".join(chr(c) for c in cut)
        return text + "..." if len(cut) < len(value) else text
    if isinstance(value, str):
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + "..."
        return value
    if isinstance(value, _SEQUENCES):
        kind = tuple if isinstance(value, tuple) else list
        items = [_convert(v, truncate_length) for v in value[:truncate_length]] \
            if truncate_length is not None else [_convert(v, truncate_length) for v in value]
        if truncate_length is not None and len(value) > truncate_length:
            items.append("...")
        return kind(items)
    if isinstance(value, np.number):
        return value.item()
    if isinstance(value, bool | float | int):
        return value
    return message_to_ordereddict(value, truncate_length=truncate_length)


def message_to_ordereddict(msg: Any, *, truncate_length: int | None = None) -> OrderedDict:
    """The fields of ``msg`` (nested messages too) as an OrderedDict, in definition order."""
    return OrderedDict(
        (name, _convert(getattr(msg, name), truncate_length)) for name in _fields(msg)
    )


def message_to_yaml(msg: Any, *, truncate_length: int | None = None) -> str:
    """Block-style YAML of ``msg``, as rosidl_runtime_py.message_to_yaml writes it."""
    return yaml.dump(
        message_to_ordereddict(msg, truncate_length=truncate_length),
        Dumper=_Dumper,
        allow_unicode=True,
        width=sys.maxsize,
        default_flow_style=False,
    )


def _csv_value(value: Any, truncate_length: int | None) -> str:
    if isinstance(value, _SEQUENCES):
        parts = []
        for i, v in enumerate(value):
            if truncate_length is not None and i >= truncate_length:
                parts.append("...")
                break
            parts.append(_csv_value(v, truncate_length))
        return ",".join(parts)
    if isinstance(value, bytes):
        cut = value if truncate_length is None else value[:truncate_length]
        return str(cut + b"..." if len(cut) < len(value) else value)
    if isinstance(value, str):
        text = value if truncate_length is None else value[:truncate_length]
        return text + "..." if len(text) < len(value) else value
    if isinstance(value, bool | float | int | np.number):
        return str(value)
    return message_to_csv(value, truncate_length=truncate_length)


def message_to_csv(msg: Any, *, truncate_length: int | None = None) -> str:
    """Every leaf field of ``msg``, depth first, comma separated (ros2 topic echo --csv)."""
    return ",".join(_csv_value(getattr(msg, name), truncate_length) for name in _fields(msg))


try:  # the real thing, where a ROS install provides it
    from rosidl_runtime_py import message_to_csv as _ros_csv
    from rosidl_runtime_py import message_to_yaml as _ros_yaml
except ImportError:
    to_yaml, to_csv = message_to_yaml, message_to_csv
else:
    to_yaml, to_csv = _ros_yaml, _ros_csv
