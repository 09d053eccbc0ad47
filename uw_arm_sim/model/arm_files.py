"""Arm files: a described arm from YAML (a shipped name or a path), and back; or from a URDF
and its hydrodynamics file (``uw_arm_sim.model.urdf``).

The ``arm_description`` parameter names an arm for every node; :func:`arm_from_parameter`
reads it with errors that name the parameter, the file and the field. Also here: the
bounds a scenario derives from the arm alone (its reach, its highest point, V_f in a given
sea). numpy and YAML, no ROS.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import yaml

from uw_arm_sim.model import dynamics
from uw_arm_sim.model.arm import (
    ArmDescription,
    ArmModel,
    description_from_dict,
    description_to_dict,
    model_from_description,
)
from uw_arm_sim.model.config import CONFIG_DIRS
from uw_arm_sim.model.sea import OceanParams, fluid_speed_bound
from uw_arm_sim.model.urdf import description_from_urdf

#: The parameter that names a scenario's arm; "" is the paper case's own plant.
ARM_PARAMETER = "arm_description"


def arm_path(name_or_path: str) -> Path:
    """A shipped arm by name (config/arms/<name>.yaml), or a path to a file (an arm file,
    a URDF's hydrodynamics file, or a bare .urdf)."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml", ".urdf") and candidate.exists():
        return candidate
    for config_dir in CONFIG_DIRS:
        shipped = config_dir / "arms" / f"{name_or_path}.yaml"
        if shipped.exists():
            return shipped
    names = sorted({p.stem for d in CONFIG_DIRS for p in (d / "arms").glob("*.yaml")})
    raise FileNotFoundError(f"no arm '{name_or_path}'; shipped: {', '.join(names)}")


def load_description(name_or_path: str) -> ArmDescription:
    """The arm description of a YAML file; errors name the file and the field.

    Refused too: an arm whose H* is not positive definite at some q
    (``dynamics.indefinite_inertia``), which no integrator could run.
    """
    path = arm_path(name_or_path)
    try:
        desc = _read_arm(path)
    except (ValueError, yaml.YAMLError, OSError) as err:
        raise ValueError(f"{path}: {err}") from None
    bad = dynamics.indefinite_inertia(arm_model(desc))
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


def _read_arm(path: Path) -> ArmDescription:
    """An arm file; a hydrodynamics file naming its ``urdf`` (relative to the file); or a
    bare URDF (a dry arm at the default base)."""
    if path.suffix == ".urdf":
        return description_from_urdf(path.read_text(), {}, where=str(path))
    data = yaml.safe_load(path.read_text())
    if isinstance(data, dict) and "urdf" in data:
        if not isinstance(data["urdf"], str):
            raise ValueError(f"urdf must be a path to a URDF file, got {data['urdf']!r}")
        urdf = path.parent / data["urdf"]
        if not urdf.exists():
            raise ValueError(f"urdf: no file {urdf}")
        return description_from_urdf(urdf.read_text(), data, where=f"urdf {urdf}")
    if isinstance(data, dict) and "source_urdf" in data:  # /plant/arm_description's own
        raise ValueError("source_urdf is what the plant records of a URDF arm: an arm file "
                         "names its URDF with urdf: (a path)")
    return description_from_dict(data)


def arm_from_parameter(name_or_path: str) -> ArmDescription:
    """The arm the ``arm_description`` parameter names; ValueError naming the parameter,
    the file and the field that is wrong (or the shipped arms, for an unknown name)."""
    try:
        return load_description(name_or_path)
    except FileNotFoundError as err:
        raise ValueError(f"{ARM_PARAMETER}: {err}") from None
    except ValueError as err:
        raise ValueError(f"{ARM_PARAMETER} '{name_or_path}': {err}") from None


def reach(desc: ArmDescription) -> float:
    """An upper bound on how far any point of the arm gets from its base, m."""
    joints = sum(float(np.linalg.norm(link.origin)) for link in desc.links)
    tips = max(max(link.length, float(np.linalg.norm(link.centroid))) for link in desc.links)
    return joints + tips


def highest_point(desc: ArmDescription) -> float:
    """A bound on the height of the arm's hydro points, m: exact for an arm whose joint axes
    are all vertical (it moves in a horizontal plane), base + reach otherwise."""
    model = arm_model(desc)
    q0 = np.zeros(desc.dof)
    axes = dynamics.frames(q0, model).screw[:, :3]
    if np.allclose(np.abs(axes[:, 2]), 1.0, rtol=0.0, atol=1e-12):
        return float(np.max(dynamics.hydro_points(q0, model)[:, 2]))
    return desc.base[2] + reach(desc)


def speed_bound(desc: ArmDescription, ocean: OceanParams) -> float:
    """V_f: the largest fluid speed the arm can meet (the waves are strongest highest up)."""
    return float(fluid_speed_bound(ocean, min(highest_point(desc), 0.0)))


@functools.lru_cache(maxsize=64)
def arm_model(desc: ArmDescription) -> ArmModel:
    # Bounded: a Monte Carlo over the true arm makes one description per draw.
    return model_from_description(desc)


def description_yaml(desc: ArmDescription) -> str:
    """The YAML text of a description (what /plant/arm_description carries)."""
    return yaml.safe_dump(description_to_dict(desc), sort_keys=False)


def description_from_yaml(text: str) -> ArmDescription:
    """The description of :func:`description_yaml`'s text; ValueError if it is not one."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ValueError(f"arm description is not YAML: {err}") from None
    return description_from_dict(data)
