"""ROS parameters from the core's frozen dataclasses, so each default is written once.

Each field of a parameter dataclass becomes a ROS parameter of the same name
with the field's default; a change is accepted only if the dataclass accepts
it (its ``__post_init__`` names what is wrong).
"""
from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import yaml
from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from uw_arm_sim.graph import param_names
from uw_arm_sim.model.arm import ArmDescription
from uw_arm_sim.model.arm_files import ARM_PARAMETER, arm_from_parameter
from uw_arm_sim.model.config import coerce_fields

T = TypeVar("T")


def _ros_default(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


def dataclass_names(cls: type, exclude: tuple[str, ...] = ()) -> list[str]:
    """The field names of a parameter dataclass, less ``exclude``."""
    return [f.name for f in dataclasses.fields(cls) if f.name not in exclude]


def declare_dataclass(node: Node, cls: type[T], exclude: tuple[str, ...] = (),
                      read_only: bool = False) -> T:
    """Declare every field of ``cls`` on ``node``; the instance from the values given.

    ``read_only``: the node takes the values at start only, so ``ros2 param set`` is
    refused (a parameter is either applied live, see :func:`on_valid_change`, or read-only).
    """
    defaults = cls()
    names = dataclass_names(cls, exclude)
    for name in names:
        node.declare_parameter(
            name, _ros_default(getattr(defaults, name)),
            ParameterDescriptor(description=f"{cls.__name__}.{name}"
                                + (" (read-only: set at start)" if read_only else ""),
                                read_only=read_only))
    return dataclass_from_node(node, cls, names)


def values_from_node(node: Node, names: list[str],
                     changed: list[Parameter] | None = None) -> dict[str, Any]:
    """The node's values of ``names``, with ``changed`` applied."""
    values = {name: node.get_parameter(name).value for name in names}
    values.update({p.name: p.value for p in changed or () if p.name in values})
    return values


def dataclass_from_node(node: Node, cls: type[T], names: list[str],
                        changed: list[Parameter] | None = None) -> T:
    """The instance of ``cls`` from the node's parameters, with ``changed`` applied."""
    return coerce_fields(cls, values_from_node(node, names, changed))


def on_valid_change(node: Node, cls: type[T] | Callable[[dict[str, Any]], T],
                    names: list[str], apply: Callable[[T], None],
                    check: Callable[[T], None] = lambda _: None) -> None:
    """Validate each change of ``names`` through ``cls`` (and ``check``); refuse a bad one.

    ``cls`` is a parameter dataclass, or a function building the parameters from
    the values by name (raising ValueError or TypeError). The refusal carries the
    reason, and the node keeps its parameters as they were.
    """
    build = (lambda values: coerce_fields(cls, values)) if dataclasses.is_dataclass(cls) \
        else cls

    def callback(params: list[Parameter]) -> SetParametersResult:
        if not any(p.name in names for p in params):
            return SetParametersResult(successful=True)
        try:
            value = build(values_from_node(node, names, params))
            check(value)
        except (ValueError, TypeError) as err:
            node.get_logger().error(f"refused parameter change: {err}")
            return SetParametersResult(successful=False, reason=str(err))
        apply(value)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(callback)


def declare_arm(node: Node, owner: str) -> ArmDescription | None:
    """Declare the read-only ``arm_description``; the arm it names, None if it is ''.

    ``owner`` says what runs without it (the paper case's plant, or law). ValueError
    names the parameter, the file and the field that is wrong.
    """
    name = node.declare_parameter(ARM_PARAMETER, "", ParameterDescriptor(
        description=f"an arm of config/arms by name, or an arm file; '': the paper "
        f"case's {owner}", read_only=True)).value
    return arm_from_parameter(name) if name else None


def declare_min_subscriptions(node: Node) -> int:
    """Declare the read-only ``min_subscriptions`` of the controller and the ocean: as the
    plant's, 1 for the graph's peers alone, 2 with a recorder (uw_arm_sim.graph.qos)."""
    return node.declare_parameter("min_subscriptions", 1, ParameterDescriptor(
        description="readers each answer must have matched before the first input is taken: "
        "1 the peers alone, 2 with a recorder (one fewer on topics only a recorder reads)",
        read_only=True, integer_range=[IntegerRange(from_value=0, to_value=100, step=1)])).value


class UnknownParameterError(ValueError):
    """A parameter in a node's own section that the node does not declare."""


def _params_files(args: list[str]) -> list[Path]:
    """The ``--params-file`` paths of a command line's ROS arguments."""
    return [Path(args[i + 1]) for i, a in enumerate(args[:-1]) if a == "--params-file"]


def refuse_undeclared(node: Node, args: list[str] | None = None) -> None:
    """Refuse, once every parameter is declared, a parameter given for this node that it
    does not declare (UnknownParameterError, one line naming the key and the closest
    declared name); warn of one given only in a wildcard section (``/**``, shared by
    every node) unless it is one of param_names.SHARED. ``args``: the command line whose
    ``--params-file`` files say which section a key came from (default sys.argv)."""
    overrides = set(getattr(node, "_parameter_overrides", {}))  # rclpy: every value given
    known = {name for name in overrides | set(param_names.ROS_DECLARED)
             if node.has_parameter(name)}
    undeclared = overrides - known
    if not undeclared:
        return
    own: set[str] = set()
    shared: set[str] = set()
    for path in _params_files(sys.argv if args is None else args):
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError):
            continue  # rcl read it; a file gone since changes nothing here
        mine, wild = param_names.section_keys(data, node.get_fully_qualified_name())
        own |= mine
        shared |= wild
    # given here (own section, -p, parameter_overrides) unless only a wildcard gave it
    refused = {key for key in undeclared if key in own or key not in shared}
    if refused:
        raise UnknownParameterError(param_names.unknown_message(
            refused, node.list_parameters([], 0).names))
    ignored = sorted(undeclared - set(param_names.SHARED))
    if ignored:
        node.get_logger().warning(
            f"/** parameter{'s' if len(ignored) > 1 else ''} "
            f"{', '.join(repr(k) for k in ignored)} not declared by {node.get_name()}: "
            "ignored here (a wildcard section is shared by every node)")
