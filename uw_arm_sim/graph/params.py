"""ROS parameters from the core's frozen dataclasses, so each default is written once.

Each field of a parameter dataclass becomes a ROS parameter of the same name
with the field's default; a change is accepted only if the dataclass accepts
it (its ``__post_init__`` names what is wrong).
"""
from __future__ import annotations

import dataclasses
import inspect
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import yaml
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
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


#: A parameter as a node declares it: name, default, descriptor.
Declared = tuple[str, Any, ParameterDescriptor]

#: Scalar fields of the parameter dataclasses whose rules rclpy can check first, as the
#: descriptor's range (the dataclass still decides: ranges are inclusive, so 0 of a
#: positive one passes rclpy and the dataclass refuses it, naming it).
POSITIVE = ("dt", "eps", "real_time_factor", "peer_timeout", "start_timeout",
            "max_joint_speed", "max_torque", "max_fluid_speed",
            "wave_length", "depth", "g", "gamma_inertial", "gamma_drag", "gamma_friction")
NON_NEGATIVE = ("brake_gain", "safe_duration", "wave_amplitude", "current_time_constant",
                "current_sigma", "current_max_speed", "fluid_speed_bound", "steps",
                "max_command_age")


def field_docs(cls: type) -> dict[str, str]:
    """Each field's ``#:`` comment in ``cls``'s source (on its line, or the lines before):
    what it is and its unit, written once beside its default."""
    try:
        lines = inspect.getsource(cls).splitlines()
    except (OSError, TypeError):
        return {}
    docs: dict[str, str] = {}
    before: list[str] = []
    for line in lines:
        text = line.strip()
        if text.startswith("#:"):
            before.append(text[2:].strip())
            continue
        field = re.match(r"(\w+)\s*:[^#]*?(?:#:\s*(.*))?$", text)
        if field and not text.startswith(("def ", "class ", "return")):
            docs[field.group(1)] = " ".join([*before, field.group(2) or ""]).strip()
        before = []
    return docs


def dataclass_declarations(cls: type, exclude: tuple[str, ...] = (),
                           read_only: bool = False) -> list[Declared]:
    """The ROS parameters of ``cls``'s fields: the field's default, its ``#:`` comment as
    the description (with its range), a FloatingPointRange where rclpy can check one."""
    defaults, docs = cls(), field_docs(cls)
    out: list[Declared] = []
    for name in dataclass_names(cls, exclude):
        default = _ros_default(getattr(defaults, name))
        scalar = isinstance(default, float) or (isinstance(default, int)
                                                and not isinstance(default, bool))
        rule = ("> 0" if name in POSITIVE else ">= 0" if name in NON_NEGATIVE else "") \
            if scalar else ""
        text = docs.get(name) or name
        text += f"; range {rule}" if rule else ""
        text += f" ({cls.__name__}.{name}" + ("; read-only: set at start)" if read_only else ")")
        descriptor = ParameterDescriptor(description=text, read_only=read_only)
        if rule and isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=0.0, to_value=math.inf)]
        elif rule:
            descriptor.integer_range = [IntegerRange(from_value=0, to_value=2**62, step=1)]
        out.append((name, default, descriptor))
    return out


def declare_dataclass(node: Node, cls: type[T], exclude: tuple[str, ...] = (),
                      read_only: bool = False) -> T:
    """Declare every field of ``cls`` on ``node`` (:func:`dataclass_declarations`); the
    instance from the values given.

    ``read_only``: the node takes the values at start only, so ``ros2 param set`` is
    refused (a parameter is either applied live, see :func:`on_valid_change`, or read-only).
    """
    names = dataclass_names(cls, exclude)
    for declared in dataclass_declarations(cls, exclude, read_only):
        node.declare_parameter(*declared)
    return dataclass_from_node(node, cls, names)


def usage(prog: str, summary: str, groups: list[tuple[str, list[Declared]]]) -> str:
    """An executable's ``--help``: how to run it, then each group of its ROS parameters
    with its type, default, description and range."""
    lines = [f"usage: {prog} [--help] [--ros-args [-r __ns:=/NAME] [-p {prog}:NAME:=VALUE] "
             "[--params-file FILE] ...]", "", summary.strip(), ""]
    for title, declared in groups:
        lines.append(f"{title}:")
        for name, default, d in declared:
            lines.append(f"  {name} = {default!r}")
            lines.append(f"      {d.description}{_range_text(d)}")
        lines.append("")
    lines.append("Exit status: 0 done (or stopped by SIGINT/SIGTERM), 2 a parameter refused "
                 "at start, others as msg_defs/CONTRACT.md says.")
    return "\n".join(lines)


def _range_text(d: ParameterDescriptor) -> str:
    if "; range" in d.description:  # said in the words of the rule (> 0, >= 0)
        return ""
    for r in (*d.floating_point_range, *d.integer_range):
        return f"; range {r.from_value:g} to {r.to_value:g}"
    return ""


def asks_for_help(argv: list[str]) -> bool:
    """``-h`` or ``--help`` among an executable's own arguments (those before ``--ros-args``)."""
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return any(a in ("-h", "--help") for a in own)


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


def arm_declaration(owner: str) -> Declared:
    """The read-only ``arm_description`` of the plant and the controller."""
    return (ARM_PARAMETER, "", ParameterDescriptor(
        description=f"an arm of config/arms by name, or an arm file (YAML, or a URDF's "
        f"hydrodynamics file, or a bare .urdf); '': the paper case's {owner} (read-only: "
        "set at start)", read_only=True))


def declare_arm(node: Node, owner: str) -> ArmDescription | None:
    """Declare the read-only ``arm_description``; the arm it names, None if it is ''.

    ``owner`` says what runs without it (the paper case's plant, or law). ValueError
    names the parameter, the file and the field that is wrong.
    """
    name = node.declare_parameter(*arm_declaration(owner)).value
    return arm_from_parameter(name) if name else None


#: The read-only ``min_subscriptions`` of the controller and the ocean: as the plant's, 1
#: for the graph's peers alone, 2 with a recorder (uw_arm_sim.graph.qos).
MIN_SUBSCRIPTIONS: Declared = ("min_subscriptions", 1, ParameterDescriptor(
    description="readers each answer must have matched before the first input is answered: "
    "1 the peers alone, 2 with a recorder (one fewer on topics only a recorder reads); "
    "a count (read-only: set at start)",
    read_only=True, integer_range=[IntegerRange(from_value=0, to_value=100, step=1)]))


def declare_min_subscriptions(node: Node) -> int:
    """Declare :data:`MIN_SUBSCRIPTIONS`; its value."""
    return node.declare_parameter(*MIN_SUBSCRIPTIONS).value


def refusal(err: ParameterException) -> str:
    """One line for a value rclpy refused as a parameter was declared (a wrong type, a
    value out of its descriptor's range): the parameter, what was given, what it takes."""
    text = str(err)
    typed = re.fullmatch(r"Trying to set parameter '(.*)' to '(.*)' of type '(\w+)', "
                         r"expecting type '(\w+)': .*", text, re.DOTALL)
    if typed:
        name, value, given, expected = typed.groups()
        hint = " (a list: [v1, v2, ...])" if expected.endswith("_ARRAY") else ""
        return (f"parameter '{name}' takes a {_type_words(expected)}{hint}, got {value!r} "
                f"(a {_type_words(given)})")
    ranged = re.fullmatch(r"Invalid parameter value \((.*)\) for parameter\. Reason: (.*): "
                          r"(\S+)", text, re.DOTALL)
    if ranged:
        value, reason, name = ranged.groups()
        bounds = re.search(r"out of range\.? Min: ([^,]+), Max: ([^,]+),", reason)
        if bounds:  # an unbounded side (inf, or the integers' 2**62) not named
            low, high = bounds.groups()
            said = [f"min {low}"] + ([f"max {high}"] if float(high) < 1e18 else [])
            reason = f"out of range ({', '.join(said)})"
        return f"parameter '{name}' = {value}: {reason}"
    return " ".join(text.split())


def _type_words(ros_type: str) -> str:
    return ros_type.lower().replace("_", " ").replace("double", "float")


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
