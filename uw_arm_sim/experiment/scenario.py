"""A scenario: the ocean, the arm, the controller and the run length, from one YAML file.

The file is a ROS 2 parameters file (``--ros-args --params-file``) with one section
per node (``ocean``, ``plant``, ``controller``), so the node graph and the
one-process reference read the very same numbers. ROS-free.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from uw_arm_controller.law import ControllerParams
from uw_arm_sim.model.config import CONFIG_DIRS, RunParams, coerce_fields
from uw_arm_sim.model.paper_arm import ArmParams
from uw_ocean_env.ocean import OceanParams

T = TypeVar("T")

#: Run settings that one batch must share (the batch steps in lockstep).
SHARED_RUN_FIELDS = ("dt", "steps")


@dataclass(frozen=True)
class Scenario:
    ocean: OceanParams = field(default_factory=OceanParams)
    arm: ArmParams = field(default_factory=ArmParams)
    run: RunParams = field(default_factory=RunParams)
    controller: ControllerParams = field(default_factory=ControllerParams)


#: node name -> the dataclasses whose fields are that node's parameters
NODE_PARAMS: dict[str, tuple[type, ...]] = {
    "ocean": (OceanParams,),
    "plant": (ArmParams, RunParams),
    "controller": (ControllerParams, RunParams),
}


def node_sections(path: Path) -> dict[str, dict[str, Any]]:
    """The ``ros__parameters`` of each node section of a parameters file."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of node names")
    sections: dict[str, dict[str, Any]] = {}
    for node, body in data.items():
        params = (body or {}).get("ros__parameters", {}) if isinstance(body, dict) else None
        if not isinstance(params, dict):
            raise ValueError(f"{path}: section {node!r} has no ros__parameters mapping")
        sections[str(node).lstrip("/")] = params
    unknown = set(sections) - set(NODE_PARAMS) - {"recorder", "**"}
    if unknown:
        raise ValueError(f"{path}: unknown node sections {sorted(unknown)}")
    return sections


def load_scenario(path: Path | str, **controller_overrides: Any) -> Scenario:
    """The scenario of a parameters file; ``controller_overrides`` as on a command line.

    The paper case's plant only: a file whose ``/**`` names an ``arm_description`` is
    refused (``arm_scenario.load_arm_scenario`` reads it), never run as the paper arm.
    """
    sections = node_sections(Path(path))
    arm = sections.get("**", {}).get("arm_description", "")
    if arm:
        raise ValueError(f"{path}: names arm_description {arm!r}, a described arm, not the "
                         "paper case's plant (read it with arm_scenario.load_arm_scenario)")
    plant, ctrl = sections.get("plant", {}), sections.get("controller", {})
    return Scenario(
        ocean=coerce_fields(OceanParams, sections.get("ocean", {})),
        arm=coerce_fields(ArmParams, plant),
        run=coerce_fields(RunParams, plant),
        controller=coerce_fields(ControllerParams, {**ctrl, **controller_overrides}),
    )


def scenario_path(name_or_path: str) -> Path:
    """A shipped scenario by name (config/<name>.yaml), or a path to a file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") and candidate.exists():
        return candidate
    for config_dir in CONFIG_DIRS:
        shipped = config_dir / f"{name_or_path}.yaml"
        if shipped.exists():
            return shipped
    names = sorted({p.stem for d in CONFIG_DIRS for p in d.glob("*.yaml")})
    raise FileNotFoundError(f"no scenario '{name_or_path}'; shipped: {', '.join(names)}")


# -- batches: one parameter object for N arms --------------------------------------------


_VECTOR_FIELDS: dict[type, frozenset[str]] = {}


def _vector_fields(cls: type) -> frozenset[str]:
    """The fields of ``cls`` that hold a vector (tuple defaults): their last axis is not batch."""
    if cls not in _VECTOR_FIELDS:
        defaults = cls()
        _VECTOR_FIELDS[cls] = frozenset(f.name for f in dataclasses.fields(defaults)
                                        if isinstance(getattr(defaults, f.name), tuple))
    return _VECTOR_FIELDS[cls]


def params_batch_shape(params: Any) -> tuple[int, ...]:
    """The batch shape of a parameter dataclass: () unless some field holds an array."""
    vectors = _vector_fields(type(params))
    shapes = []
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if isinstance(value, np.ndarray):
            shapes.append(value.shape[:-1] if f.name in vectors else value.shape)
    return np.broadcast_shapes(*shapes) if shapes else ()


def batch_shape(sc: Scenario) -> tuple[int, ...]:
    """The batch shape that the scenario's parameters give a run."""
    return np.broadcast_shapes(*(params_batch_shape(p)
                                 for p in (sc.ocean, sc.arm, sc.run, sc.controller)))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


def stack_params(items: Sequence[T]) -> T:
    """One parameter dataclass for a batch of N arms, from N unbatched ones.

    A field whose value differs between the items becomes an array: shape (N,) for a
    float, (N, k) for a tuple of k floats; a field equal for all keeps its value (so
    it costs nothing to broadcast). Strings, bools and ints must agree: the batch
    shares one mode, one dispersion rule, one step count.
    """
    if not items:
        raise ValueError("an empty batch")
    cls = type(items[0])
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        values = [getattr(item, f.name) for item in items]
        first = values[0]
        if all(_same(v, first) for v in values[1:]):
            kwargs[f.name] = first
        elif isinstance(first, str | bool | int) and not isinstance(first, float):
            raise ValueError(f"{cls.__name__}.{f.name} must be the same for every arm of a "
                             f"batch, got {sorted(set(values))}")
        else:
            kwargs[f.name] = np.array(values, dtype=np.float64)
    return cls(**kwargs)


def stack_scenarios(scenarios: Sequence[Scenario]) -> Scenario:
    """One scenario that runs N arms at once (see :func:`stack_params`).

    The runs must share dt and the step count. The parameters carry the batch only
    where they differ: pass the closed loop an initial state of shape (N, 4)
    (:func:`initial_states`) so that the batch is N even where all are equal.
    """
    for name in SHARED_RUN_FIELDS:
        if len({getattr(sc.run, name) for sc in scenarios}) > 1:
            raise ValueError(f"the runs of a batch must share run.{name}")
    return Scenario(
        ocean=stack_params([sc.ocean for sc in scenarios]),
        arm=stack_params([sc.arm for sc in scenarios]),
        run=stack_params([sc.run for sc in scenarios]),
        controller=stack_params([sc.controller for sc in scenarios]),
    )


def initial_states(scenarios: Sequence[Scenario]) -> np.ndarray:
    """x_0 = (q_0, dq_0) of each scenario, shape (N, 4)."""
    return np.array([tuple(sc.run.initial_q) + tuple(sc.run.initial_dq) for sc in scenarios],
                    dtype=np.float64)
