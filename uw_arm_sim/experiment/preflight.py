"""``./run.sh``'s check of its scenario before any node starts. ROS-free.

``python -m uw_arm_sim.experiment.preflight SCENARIO [MODE...]`` resolves SCENARIO (a
shipped name or a parameters file) and loads it as the nodes will, for every controller
mode run.sh will run (default: :data:`MODES`), arm file included; it prints the file's
resolved path and exits 0, or prints one line naming what is wrong, as the user wrote
it, and exits 2 (the nodes' status for a bad parameter). No traceback. A key in a node's
section that the node does not declare is refused as the node would refuse it
(uw_arm_sim.graph.param_names); a ``/**`` key that no node declares is a warning on
stderr.
"""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any

import yaml

from uw_arm_sim.graph import param_names

#: The graph's nodes, whose sections a scenario may have.
GRAPH_NODES = ("plant", "controller", "ocean", "recorder")
#: What the recorder declares (uw_arm_sim.bag.recorder.Recorder), and the plant of its
#: own beside its dataclasses: names, since the experiments do not import the node layers
#: (test/test_unknown_parameters.py holds them equal to what the nodes declare).
RECORDER_PARAMETERS = ("bag_path", "topics", "overwrite", "flush_period_s", "drain_quiet_s",
                       "drain_linger_s", "drain_timeout_s", "take_period_s")
PLANT_PARAMETERS = ("arm_description", "min_subscriptions", "ack_timeout", "input_mode",
                    "joint_stops")
#: uw_arm_sim.plant.supervision.SupervisionParams's fields
SUPERVISION_PARAMETERS = ("timing", "real_time_factor", "peer_timeout", "start_timeout",
                          "max_command_age", "safe_action", "brake_gain", "on_peer_loss",
                          "safe_duration", "max_joint_speed", "max_torque", "max_fluid_speed")

#: The runs of the paper's experiment, in the order run.sh runs them.
MODES = ("adaptive_robust", "baseline")


def _fields(cls: type, exclude: tuple[str, ...] = ()) -> set[str]:
    return {f.name for f in dataclasses.fields(cls) if f.name not in exclude}


def declared(node: str, arm: bool) -> frozenset[str]:
    """The parameters ``node`` declares, for a described arm (``arm``) or the paper case."""
    from uw_arm_controller.law import ControllerParams
    from uw_arm_controller.nlink import NLinkControllerParams
    from uw_arm_sim.model.config import RunParams
    from uw_arm_sim.model.paper_arm import ArmParams
    from uw_arm_sim.model.sea import OceanParams

    names = set(param_names.ROS_DECLARED)
    if node == "plant":
        names |= set(PLANT_PARAMETERS) | _fields(RunParams) | set(SUPERVISION_PARAMETERS)
        names |= set() if arm else _fields(ArmParams)
    elif node == "controller":
        names |= {"arm_description", "min_subscriptions"} \
            | _fields(RunParams, ("steps", "initial_q", "initial_dq")) \
            | _fields(NLinkControllerParams if arm else ControllerParams)
    elif node == "ocean":
        names |= {"min_subscriptions"} | _fields(OceanParams)
    elif node == "recorder":
        names |= set(RECORDER_PARAMETERS)
    else:
        raise ValueError(f"no node {node!r}; the graph's: {', '.join(GRAPH_NODES)}")
    return frozenset(names)


def declared_by_any() -> frozenset[str]:
    """Every parameter some node of the graph declares, for any arm."""
    return frozenset().union(*(declared(n, arm) for n in GRAPH_NODES for arm in (False, True)))


def check_names(path: Path, arm: bool) -> list[str]:
    """ValueError for a key of a node's section that the node does not declare (as the
    node refuses it at start); the warnings for ``/**`` keys that no node declares."""
    data = yaml.safe_load(path.read_text()) or {}
    for node in GRAPH_NODES:
        own, _ = param_names.section_keys(data, node)
        known = declared(node, arm)
        if own - known:
            raise ValueError(f"{node}: {param_names.unknown_message(own - known, known)}")
    anyone = declared_by_any()
    shared = set().union(*(param_names.section_keys(data, node)[1] for node in GRAPH_NODES))
    return [f"/** parameter '{key}' is declared by no node: ignored"
            for key in sorted(shared - anyone)]


def check(scenario: str, modes: tuple[str, ...] = MODES) -> Path:
    """The resolved parameters file of ``scenario``; ValueError/OSError naming the problem
    (a mode the scenario's law does not have, e.g. true_model for the paper case)."""
    from uw_arm_sim.experiment.arm_scenario import arm_name_of, load_arm_scenario
    from uw_arm_sim.experiment.scenario import load_scenario, scenario_path
    from uw_arm_sim.model.sea import check_unbroken

    path = scenario_path(scenario).resolve()
    for warning in check_names(path, bool(arm_name_of(path))):
        print(f"run.sh: scenario {scenario}: warning: {warning}", file=sys.stderr)
    for mode in modes:
        sc = load_arm_scenario(path, mode=mode) if arm_name_of(path) else \
            load_scenario(path, mode=mode)
        check_unbroken(sc.ocean)  # as the ocean node refuses it
    return path


def _clean(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0] if isinstance(err, yaml.YAMLError) else " ".join(text.split())


def write_in_namespace(path: Path, namespace: str, out: Path,
                       overrides: dict[str, dict[str, Any]] | None = None) -> Path:
    """``path``'s parameters for the graph under ``namespace`` with ``overrides`` (node ->
    values), written to ``out`` (param_names.in_namespace)."""
    data = yaml.safe_load(path.read_text()) or {}
    out.write_text(yaml.safe_dump(param_names.in_namespace(data, namespace, overrides),
                                  sort_keys=False))
    return out


def parse_overrides(assignments: list[str]) -> dict[str, dict[str, Any]]:
    """``node:name:=value`` (as -p takes them; the value read as YAML, as rcl reads it)
    -> node -> {name: value}; ValueError naming a malformed one."""
    out: dict[str, dict[str, Any]] = {}
    for text in assignments:
        target, eq, value = text.partition(":=")
        node, colon, name = target.partition(":")
        if not (eq and colon and node and name):
            raise ValueError(f"expected NODE:NAME:=VALUE, got {text!r}")
        out.setdefault(node, {})[name] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    """``SCENARIO [MODE ...]``: check it, print its file; ``--write SCENARIO NAMESPACE OUT
    [NODE:NAME:=VALUE ...]``: write its parameters for the graph under /NAMESPACE (''
    the root), with those values in the nodes' own sections, to OUT and print OUT."""
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--write"]:  # SCENARIO is a file checked before: written, not checked
        if len(args) < 4:
            print("run.sh: expected --write SCENARIO NAMESPACE OUT", file=sys.stderr)
            return 2
        try:
            print(write_in_namespace(Path(args[1]), args[2], Path(args[3]),
                                     parse_overrides(args[4:])))
        except (ValueError, OSError, yaml.YAMLError) as err:
            print(f"run.sh: scenario {args[1]}: {_clean(err)}", file=sys.stderr)
            return 2
        return 0
    if len(args) < 1:
        print("run.sh: expected one SCENARIO", file=sys.stderr)
        return 2
    try:
        print(check(args[0], tuple(args[1:]) or MODES))
    except (ValueError, OSError, KeyError, TypeError, yaml.YAMLError) as err:
        print(f"run.sh: scenario {args[0]}: {_clean(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C while checking: no traceback
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
