"""Scenarios for described arms: the arm file, the ocean, the n-link law, the run.

A scenario is a ROS 2 parameters file, as for the paper case; it names its arm with
``arm_description`` in the ``/**`` section (so every node reads the same arm): a
shipped name (``config/arms/<name>.yaml``) or a path. ROS-free.
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uw_arm_controller.nlink import NLinkControllerParams
from uw_arm_sim import dynamics
from uw_arm_sim.arm import ArmDescription, ArmModel, description_from_dict, model_from_description
from uw_arm_sim.scenario import CONFIG_DIRS, RunParams, coerce_fields, stack_params
from uw_ocean_env.ocean import OceanParams, fluid_speed_bound

#: The parameter that names a scenario's arm; "" is the paper case's own plant.
ARM_PARAMETER = "arm_description"


def arm_path(name_or_path: str) -> Path:
    """A shipped arm by name (config/arms/<name>.yaml), or a path to a file."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") and candidate.exists():
        return candidate
    for config_dir in CONFIG_DIRS:
        shipped = config_dir / "arms" / f"{name_or_path}.yaml"
        if shipped.exists():
            return shipped
    names = sorted({p.stem for d in CONFIG_DIRS for p in (d / "arms").glob("*.yaml")})
    raise FileNotFoundError(f"no arm {name_or_path!r}; shipped: {', '.join(names)}")


def load_description(name_or_path: str) -> ArmDescription:
    """The arm description of a YAML file; errors name the file and the field.

    Refused too: an arm whose H* is not positive definite at some q
    (``dynamics.indefinite_inertia``), which no integrator could run.
    """
    path = arm_path(name_or_path)
    try:
        desc = description_from_dict(yaml.safe_load(path.read_text()))
    except (ValueError, yaml.YAMLError) as err:
        raise ValueError(f"{path}: {err}") from None
    bad = dynamics.indefinite_inertia(_model(desc))
    if bad is not None:
        q, ratio = bad
        scaled = [f"links[{i}]" for i, link in enumerate(desc.links) if link.scale_joint]
        hint = f"; the added mass of {', '.join(scaled)} is scaled by cos q_j and must not " \
            "outweigh the link's rigid mass and inertia" if scaled else \
            "; a joint that moves no mass or inertia about its axis makes H* singular"
        raise ValueError(f"{path}: H* (mass matrix with added mass) is not positive definite "
                         f"at q = {np.round(q, 3).tolist()} rad (smallest eigenvalue "
                         f"{ratio:.3g} of the largest){hint}")
    return desc


def arm_from_parameter(name_or_path: str) -> ArmDescription:
    """The arm the ``arm_description`` parameter names; ValueError naming the parameter,
    the file and the field that is wrong (or the shipped arms, for an unknown name)."""
    try:
        return load_description(name_or_path)
    except FileNotFoundError as err:
        raise ValueError(f"{ARM_PARAMETER}: {err}") from None
    except ValueError as err:
        raise ValueError(f"{ARM_PARAMETER} {name_or_path!r}: {err}") from None


def reach(desc: ArmDescription) -> float:
    """An upper bound on how far any point of the arm gets from its base, m."""
    joints = sum(float(np.linalg.norm(link.origin)) for link in desc.links)
    tips = max(max(link.length, float(np.linalg.norm(link.centroid))) for link in desc.links)
    return joints + tips


def highest_point(desc: ArmDescription) -> float:
    """A bound on the height of the arm's hydro points, m: exact for an arm whose joint axes
    are all vertical (it moves in a horizontal plane), base + reach otherwise."""
    from uw_arm_sim import dynamics

    model = _model(desc)
    q0 = np.zeros(desc.dof)
    axes = dynamics.frames(q0, model).screw[:, :3]
    if np.allclose(np.abs(axes[:, 2]), 1.0, rtol=0.0, atol=1e-12):
        return float(np.max(dynamics.hydro_points(q0, model)[:, 2]))
    return desc.base[2] + reach(desc)


def speed_bound(desc: ArmDescription, ocean: OceanParams) -> float:
    """V_f: the largest fluid speed the arm can meet (the waves are strongest highest up)."""
    return float(fluid_speed_bound(ocean, min(highest_point(desc), 0.0)))


def nlink_controller(values: dict[str, Any], desc: ArmDescription,
                     ocean: OceanParams) -> NLinkControllerParams:
    """The n-link law's parameters from a controller section; V_f derived if not given."""
    n = desc.dof
    defaults: dict[str, Any] = {"K": (10.0,) * n, "K_D": (50.0,) * n,
                                "amplitude": (0.5,) * n}
    known = {f.name for f in dataclasses.fields(NLinkControllerParams)}
    kwargs = dict(defaults)
    for name, value in values.items():
        if name in known:
            kwargs[name] = tuple(float(v) for v in value) if isinstance(value, list) else value
    if float(kwargs.get("fluid_speed_bound", 0.0)) <= 0.0:
        kwargs["fluid_speed_bound"] = speed_bound(desc, ocean)
    for name in ("gamma_inertial", "gamma_drag", "gamma_friction", "eps", "omega",
                 "fluid_speed_bound"):
        if name in kwargs:
            kwargs[name] = float(kwargs[name])
    return NLinkControllerParams(**kwargs)


@dataclass(frozen=True)
class ArmScenario:
    description: ArmDescription
    ocean: OceanParams = field(default_factory=OceanParams)
    run: RunParams = field(default_factory=RunParams)
    controller: NLinkControllerParams | None = None
    arm_name: str = ""

    @property
    def model(self) -> ArmModel:
        return _model(self.description)


def stack_arm_scenarios(scenarios: Sequence[ArmScenario]) -> ArmScenario:
    """One scenario that runs B copies of one arm at once: its ocean and controller hold
    an array (first axis B) in each field that differs (``scenario.stack_params``).

    The copies must share the arm and the run; give ``arm_loop.steps`` x0 of shape
    (B, 2n) so that the batch is B even where all the parameters are equal.
    """
    if not scenarios:
        raise ValueError("an empty batch")
    first = scenarios[0]
    for sc in scenarios[1:]:
        if sc.description != first.description:
            raise ValueError("the runs of a batch must share the arm description")
        if sc.run != first.run:
            raise ValueError("the runs of a batch must share their run parameters")
    return dataclasses.replace(first, ocean=stack_params([sc.ocean for sc in scenarios]),
                               controller=stack_params([sc.controller for sc in scenarios]))


@functools.lru_cache(maxsize=64)
def _model(desc: ArmDescription) -> ArmModel:
    # Bounded: a Monte Carlo over the true arm makes one description per draw.
    return model_from_description(desc)


def name_or_arm(desc: ArmDescription) -> str:
    return repr(desc.name)


def arm_name_of(path: Path | str) -> str:
    """The ``arm_description`` a parameters file names, "" for the paper case's plant."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    common = (data.get("/**") or {}).get("ros__parameters", {}) if isinstance(data, dict) else {}
    return str(common.get(ARM_PARAMETER, ""))


def load_arm_scenario(path: Path | str, **controller_overrides: Any) -> ArmScenario:
    """The :class:`ArmScenario` of a parameters file that names an arm."""
    from uw_arm_sim.scenario import node_sections

    name = arm_name_of(path)
    if not name:
        raise ValueError(f"{path}: no {ARM_PARAMETER} in its /** section")
    sections = node_sections(Path(path))
    desc = load_description(name)
    ocean = coerce_fields(OceanParams, sections.get("ocean", {}))
    plant = sections.get("plant", {})
    run = coerce_fields(RunParams, plant)
    for key in ("initial_q", "initial_dq"):
        if key not in plant:
            zeros: tuple[float, ...] = (0.0,) * desc.dof
            run = dataclasses.replace(run, initial_q=zeros) if key == "initial_q" \
                else dataclasses.replace(run, initial_dq=zeros)
        elif len(getattr(run, key)) != desc.dof:
            raise ValueError(f"{path}: plant.{key} must have {desc.dof} entries for arm "
                             f"{name_or_arm(desc)}, got {list(getattr(run, key))}")
    ctrl = {**sections.get("controller", {}), **controller_overrides}
    return ArmScenario(desc, ocean, run, nlink_controller(ctrl, desc, ocean), name)
