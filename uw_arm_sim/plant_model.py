"""What the plant node steps: the paper case's two-link plant, or a described n-link arm.

ROS-free. Both offer the same few calls, so the node converts messages and calls
one of them without knowing which arm it runs:

- :class:`PaperPlant`: ``uw_arm_sim.plant`` (MODEL.md 4), the paper case's ``ArmParams``;
  the true parameters are (a1, a2, a3, b1, b2).
- :class:`DescribedPlant`: ``uw_arm_sim.dynamics`` for an ``ArmDescription`` (any n,
  lumped or strip hydro points); the true parameters are those the n-link law
  estimates (``uw_arm_controller.nlink.parameters``), named by its structure.

The same calls, in the same order, as the one-process references
(``uw_arm_sim.closed_loop`` and ``uw_arm_sim.arm_loop``), so the graph equals them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import yaml
from numpy.typing import NDArray

from uw_arm_controller import nlink
from uw_arm_sim import dynamics, plant, topics
from uw_arm_sim.arm import (
    ArmDescription,
    ArmModel,
    description_from_dict,
    description_to_dict,
    model_from_description,
)

Array = NDArray[np.float64]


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


@dataclass(frozen=True)
class PaperPlant:
    """The paper case's plant (uw_arm_sim.plant), as the plant node has always run it."""

    arm: plant.ArmParams
    dof: int = 2
    labels: tuple[str, ...] = topics.ESTIMATE_LABELS  #: of the true parameters
    description: ArmDescription | None = None  #: none: the paper plant is not described

    def hydro_points(self, q: Array) -> Array:
        return plant.hydro_points(q, self.arm)

    def actual_parameters(self, q: Array) -> Array:
        return plant.actual_parameters(q, self.arm)

    def step(self, x: Array, tau: Array, u_fluid: Array, dt: float) -> Array:
        return plant.step(x, tau, u_fluid, dt, self.arm)


@dataclass(frozen=True)
class DescribedPlant:
    """An n-link arm of an :class:`ArmDescription` (uw_arm_sim.dynamics)."""

    description: ArmDescription
    model: ArmModel = field(init=False)
    structure: nlink.Structure = field(init=False)

    def __post_init__(self) -> None:
        model = model_from_description(self.description)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "structure", nlink.structure(model))

    @property
    def dof(self) -> int:
        return self.model.dof

    @property
    def labels(self) -> tuple[str, ...]:
        """Names of the true parameters: the n-link law's estimated parameters."""
        return self.structure.names

    @property
    def n_points(self) -> int:
        return self.model.n_points

    def hydro_points(self, q: Array) -> Array:
        return dynamics.hydro_points(q, self.model)

    def actual_parameters(self, q: Array) -> Array:
        return nlink.parameters(q, self.model, self.structure)

    def step(self, x: Array, tau: Array, u_fluid: Array, dt: float) -> Array:
        return dynamics.step(x, tau, u_fluid, dt, self.model)


PlantModel = PaperPlant | DescribedPlant
