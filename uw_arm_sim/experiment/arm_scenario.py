"""Scenarios for described arms: the arm file, the ocean, the n-link law, the run.

A scenario is a ROS 2 parameters file, as for the paper case; it names its arm with
``arm_description`` in the ``/**`` section (so every node reads the same arm): a
shipped name (``config/arms/<name>.yaml``) or a path. ROS-free.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uw_arm_controller.nlink import GAIN_FIELDS, NLinkControllerParams, nlink_controller
from uw_arm_sim.experiment.scenario import stack_params
from uw_arm_sim.model.arm import ArmDescription, ArmModel
from uw_arm_sim.model.arm_files import ARM_PARAMETER, arm_model, load_description
from uw_arm_sim.model.config import RunParams, coerce_fields
from uw_arm_sim.model.limits import check_trajectory
from uw_arm_sim.model.sea import OceanParams


@dataclass(frozen=True)
class ArmScenario:
    description: ArmDescription
    ocean: OceanParams = field(default_factory=OceanParams)
    run: RunParams = field(default_factory=RunParams)
    controller: NLinkControllerParams | None = None
    arm_name: str = ""
    #: a batch's true arm per copy where they differ in added mass or drag
    #: (:func:`stack_arm_scenarios`); () is ``description`` for every copy
    true_arms: tuple[ArmDescription, ...] = ()
    #: the plant's joint stops at the position limits (plant.joint_stops)
    joint_stops: bool = False

    @property
    def model(self) -> ArmModel:
        return arm_model(self.description)

    def true_models(self) -> tuple[ArmModel, ...]:
        """The true arm of each copy, () when they are all ``model``."""
        return tuple(arm_model(d) for d in self.true_arms)


def geometry(desc: ArmDescription) -> ArmDescription:
    """The arm without its added mass and drag: what the law's regressor, its dry start
    and the hydro points depend on (uw_arm_sim.model.linear_params)."""
    return dataclasses.replace(desc, links=tuple(
        dataclasses.replace(link, added_mass=(0.0, 0.0, 0.0), added_inertia=(0.0, 0.0, 0.0),
                            drag=0.0) for link in desc.links))


def stack_arm_scenarios(scenarios: Sequence[ArmScenario]) -> ArmScenario:
    """One scenario that runs B copies of one arm at once: its ocean and controller hold
    an array (first axis B) in each field that differs (``scenario.stack_params``).

    The copies must share the arm's geometry and the run; their true arms may differ in
    added mass and drag (a sweep over them): then ``true_arms`` holds each copy's and
    the law keeps the first's description, which it reads only for the geometry. Give
    ``arm_loop.steps`` x0 of shape (B, 2n) so that the batch is B even where all the
    parameters are equal.
    """
    if not scenarios:
        raise ValueError("an empty batch")
    first = scenarios[0]
    for sc in scenarios[1:]:
        if sc.description != first.description \
                and geometry(sc.description) != geometry(first.description):
            raise ValueError("the runs of a batch must share the arm description, but for "
                             "its added mass and drag")
        if sc.run != first.run:
            raise ValueError("the runs of a batch must share their run parameters")
    arms = tuple(sc.description for sc in scenarios)
    return dataclasses.replace(first, ocean=stack_params([sc.ocean for sc in scenarios]),
                               controller=stack_params([sc.controller for sc in scenarios]),
                               true_arms=arms if len(set(arms)) > 1 else ())


def name_or_arm(desc: ArmDescription) -> str:
    return repr(desc.name)


def arm_name_of(path: Path | str) -> str:
    """The ``arm_description`` a parameters file names, "" for the paper case's plant."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    common = (data.get("/**") or {}).get("ros__parameters", {}) if isinstance(data, dict) else {}
    return str(common.get(ARM_PARAMETER, ""))


def load_arm_scenario(path: Path | str, derive_gains: bool = False,
                      **controller_overrides: Any) -> ArmScenario:
    """The :class:`ArmScenario` of a parameters file that names an arm; with
    ``derive_gains``, its controller's gains are left out and derived (the arm on the
    default gains, nlink.default_gains)."""
    from uw_arm_sim.experiment.scenario import node_sections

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
    if derive_gains:
        ctrl = {k: v for k, v in ctrl.items() if k not in GAIN_FIELDS}
    controller = nlink_controller(ctrl, desc, ocean, run.dt_ns / 1e9)
    check_trajectory(desc, controller.q0, controller.amplitude, float(controller.omega))
    stops = plant.get("joint_stops", False)
    if not isinstance(stops, bool):
        raise ValueError(f"{path}: plant.joint_stops must be true or false, got {stops!r}")
    return ArmScenario(desc, ocean, run, controller, name, joint_stops=stops)
