"""Honest parameters: every parameter of every node is applied live or read-only.

Each parameter of the plant, controller, ocean and recorder (the paper case and a
described arm) is set to a valid and to an invalid value: a live one takes the valid value
(the node's effective settings change) and refuses the invalid one with a reason, leaving
both the parameter and the settings as they were; a read-only one refuses any change and
says so (what ``ros2 param set`` prints).
"""
from __future__ import annotations

import math
from typing import Any

import pytest
from rclpy.parameter import Parameter

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.bag.recorder import Recorder
from uw_arm_sim.plant.node import PlantNode
from uw_ocean_env.node import OceanNode

ARM = Parameter("arm_description", value="three_link")

#: Valid values where the generic rule (numbers times 1.5, or + 0.5 from 0) does not fit.
VALID: dict[str, Any] = {"mode": "baseline", "dispersion": "exact", "current_seed": 3,
                         "use_sim_time": True, "current_sigma": 0.0, "current_max_speed": 5.0,
                         "wave_amplitude": 0.6}
#: Semantically invalid values (the node's own validation refuses them, not the type).
INVALID: dict[str, Any] = {"mode": "no_such_mode", "dispersion": "no_such_rule",
                           "current_seed": -1}


def valid_value(name: str, value: Any) -> Any:
    if name in VALID:
        return VALID[name]
    if name in ("theta_min", "theta_max") and value:  # the box widened stays a box
        return [v + (1.0 if name == "theta_max" else -1.0) for v in value]
    if isinstance(value, bool):
        return not value
    if isinstance(value, float):
        return value * 1.5 if value else 0.5
    if isinstance(value, int):
        return value + 1
    if isinstance(value, list) and all(isinstance(v, float) for v in value):
        return [v * 1.5 if v else 0.5 for v in value]
    raise AssertionError(f"no valid value for {name} = {value!r}")


def invalid_value(name: str, value: Any) -> Any:
    if name in INVALID:
        return INVALID[name]
    if isinstance(value, bool):
        return "not a bool"  # refused by type
    if isinstance(value, float):
        return math.nan
    if isinstance(value, list) and all(isinstance(v, float) for v in value):
        return [math.nan] * len(value)
    raise AssertionError(f"no invalid value for {name} = {value!r}")


def changed(value: Any) -> Any:
    """Another value of the same type (what a read-only parameter must refuse)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value + 1
    if isinstance(value, str):
        return value + "x"
    if isinstance(value, list):
        return value[:1] if value and isinstance(value[0], str) else [v + 1 for v in value]
    raise AssertionError(f"no other value for {value!r}")


def effect(node: Any, name: str) -> Any:
    """What the node now uses for ``name``."""
    if name == "use_sim_time":
        return node.get_clock().ros_time_is_active
    if isinstance(node, Recorder | PlantNode):
        return getattr(node, name)
    value = getattr(node.params, name)
    return list(value) if isinstance(value, tuple) else value


def same(a: Any, b: Any) -> bool:
    return list(a) == list(b) if isinstance(a, list | tuple) else a == b


def nodes(tmp_path) -> list[tuple[str, Any]]:
    return [
        ("plant", lambda ctx: PlantNode(context=ctx)),
        ("plant-arm", lambda ctx: PlantNode(context=ctx, parameter_overrides=[ARM])),
        ("controller", lambda ctx: ControllerNode(context=ctx)),
        ("controller-arm", lambda ctx: ControllerNode(context=ctx, parameter_overrides=[
            ARM, Parameter("fluid_speed_bound", value=1.0)])),
        ("ocean", lambda ctx: OceanNode(context=ctx)),
        ("recorder", lambda ctx: Recorder(context=ctx, parameter_overrides=[
            Parameter("bag_path", value=str(tmp_path / "bag"))])),
    ]


CASES = ["plant", "plant-arm", "controller", "controller-arm", "ocean", "recorder"]


@pytest.mark.parametrize("case", CASES)
def test_every_parameter_is_live_or_read_only(context, tmp_path, case):
    make = dict(nodes(tmp_path))[case]
    node = make(context)
    try:
        names = sorted(node._parameters)
        assert len(names) > 3
        live = []
        for name in names:
            before = node.get_parameter(name).value
            if node.describe_parameter(name).read_only:
                (result,) = node.set_parameters([Parameter(name, value=changed(before))])
                assert not result.successful, name
                assert "read-only" in result.reason, (name, result.reason)
                assert same(node.get_parameter(name).value, before), name
                continue
            live.append(name)
            good = valid_value(name, before)
            (result,) = node.set_parameters([Parameter(name, value=good)])
            assert result.successful, (name, good, result.reason)
            assert same(node.get_parameter(name).value, good), name
            assert same(effect(node, name), good), (name, effect(node, name), good)
            bad = invalid_value(name, good)
            (result,) = node.set_parameters([Parameter(name, value=bad)])
            assert not result.successful, (name, bad)
            assert result.reason, name
            assert same(node.get_parameter(name).value, good), name
            assert same(effect(node, name), good), name
        expected_live = {
            "plant": {"ack_timeout"}, "plant-arm": {"ack_timeout"},
            "recorder": {"drain_quiet_s", "drain_linger_s", "drain_timeout_s", "take_period_s"},
        }.get(case)
        if expected_live is not None:
            assert set(live) == expected_live | {"use_sim_time"}
        else:  # the law's gains and mode, the ocean's sea: all live
            assert "mode" in live or "current" in live
    finally:
        node.destroy_node()
