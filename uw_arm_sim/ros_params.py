"""ROS parameters from the core's frozen dataclasses, so each default is written once.

Each field of a parameter dataclass becomes a ROS parameter of the same name
with the field's default; a change is accepted only if the dataclass accepts
it (its ``__post_init__`` names what is wrong).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from uw_arm_sim.scenario import coerce_fields

T = TypeVar("T")


def _ros_default(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def dataclass_names(cls: type, exclude: tuple[str, ...] = ()) -> list[str]:
    """The field names of a parameter dataclass, less ``exclude``."""
    return [f.name for f in dataclasses.fields(cls) if f.name not in exclude]


def declare_dataclass(node: Node, cls: type[T], exclude: tuple[str, ...] = ()) -> T:
    """Declare every field of ``cls`` on ``node``; the instance from the values given."""
    defaults = cls()
    names = dataclass_names(cls, exclude)
    for name in names:
        node.declare_parameter(
            name, _ros_default(getattr(defaults, name)),
            ParameterDescriptor(description=f"{cls.__name__}.{name}"))
    return dataclass_from_node(node, cls, names)


def dataclass_from_node(node: Node, cls: type[T], names: list[str],
                        changed: list[Parameter] | None = None) -> T:
    """The instance of ``cls`` from the node's parameters, with ``changed`` applied."""
    values = {name: node.get_parameter(name).value for name in names}
    for p in changed or ():
        if p.name in values:
            values[p.name] = p.value
    return coerce_fields(cls, values)


def on_valid_change(node: Node, cls: type[T], names: list[str],
                    apply: Callable[[T], None],
                    check: Callable[[T], None] = lambda _: None) -> None:
    """Validate each parameter change through ``cls`` (and ``check``); refuse a bad one.

    The refusal carries the reason, and the node keeps its parameters as they were.
    """

    def callback(params: list[Parameter]) -> SetParametersResult:
        if not any(p.name in names for p in params):
            return SetParametersResult(successful=True)
        try:
            value = dataclass_from_node(node, cls, names, params)
            check(value)
        except (ValueError, TypeError) as err:
            node.get_logger().error(f"refused parameter change: {err}")
            return SetParametersResult(successful=False, reason=str(err))
        apply(value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)
