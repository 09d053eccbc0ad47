"""What the plant node steps: the paper case's two-link plant, or a described n-link arm.

ROS-free. Both offer the same few calls, so the node converts messages and calls
one of them without knowing which arm it runs:

- :class:`PaperPlant`: ``uw_arm_sim.model.paper_arm`` (MODEL.md 4), the paper case's ``ArmParams``;
  the true parameters are (a1, a2, a3, b1, b2). Its RK4 step is compiled
  (``paper_kernels.step``): ``paper_arm.step`` to the rounding of its 2x2 solve, which
  depends on the BLAS numpy loads.
- :class:`DescribedPlant`: ``uw_arm_sim.model.dynamics`` for an ``ArmDescription`` (any n,
  lumped or strip hydro points); the true parameters are those the n-link law
  estimates (``uw_arm_sim.model.linear_params.parameters``), named by its structure.

The same calls, in the same order, as the one-process references
(``uw_arm_sim.experiment.closed_loop`` and ``uw_arm_sim.experiment.arm_loop``), so the
graph equals them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uw_arm_sim.graph import topics
from uw_arm_sim.model import dynamics, limits, linear_params, paper_arm, paper_kernels
from uw_arm_sim.model.arm import (
    ArmDescription,
    ArmModel,
    model_from_description,
)
from uw_arm_sim.model.urdf import description_urdf, paper_description_of, robot_description

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PaperPlant:
    """The paper case's plant (uw_arm_sim.model.paper_arm): one arm stepped by
    paper_kernels.step, a batch by paper_arm.step."""

    arm: paper_arm.ArmParams
    dof: int = 2
    labels: tuple[str, ...] = topics.ESTIMATE_LABELS  #: of the true parameters
    joint_names: tuple[str, ...] = topics.JOINT_NAMES
    description: ArmDescription | None = None  #: none: the paper plant is not described
    #: the arm for paper_kernels.step (paper_arm.step compiled); None: a batch
    one: paper_kernels.OneArm | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "one", paper_kernels.one_arm(self.arm))
        if self.one is not None:  # load the machine code now, not in the run's first step
            paper_kernels.step(np.zeros(4), np.zeros(2), np.zeros((2, 3)), 1e-3, self.one)

    def hydro_points(self, q: Array) -> Array:
        return paper_arm.hydro_points(q, self.arm)

    def actual_parameters(self, q: Array) -> Array:
        return paper_arm.actual_parameters(q, self.arm)

    def applied_torque(self, tau: Array) -> Array:
        return tau  # the paper's joints have no effort limits

    def step(self, x: Array, tau: Array, u_fluid: Array, dt: float) -> Array:
        if self.one is not None and np.ndim(x) == 1:
            return paper_kernels.step(x, tau, u_fluid, dt, self.one)
        return paper_arm.step(x, tau, u_fluid, dt, self.arm)

    def urdf(self) -> str:
        """The arm as URDF (/robot_description): Table 1's rigid links."""
        return description_urdf(paper_description_of(self.arm))


@dataclass(frozen=True)
class DescribedPlant:
    """An n-link arm of an :class:`ArmDescription` (uw_arm_sim.model.dynamics)."""

    description: ArmDescription
    #: the joints' position limits stop them (a scenario's plant.joint_stops; the arm's
    #: own joint_stops too)
    joint_stops: bool = False
    model: ArmModel = field(init=False)
    structure: linear_params.Structure = field(init=False)
    effort_bounds: Array | None = field(init=False)  #: N m, (n,); None: unlimited
    stops: tuple[Array, Array] | None = field(init=False)  #: (lower, upper), rad

    def __post_init__(self) -> None:
        model = model_from_description(self.description)
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "structure", linear_params.structure(model))
        object.__setattr__(self, "effort_bounds", limits.effort_bounds(self.description))
        stops = self.joint_stops or self.description.joint_stops
        object.__setattr__(self, "stops",
                           limits.position_bounds(self.description) if stops else None)

    @property
    def dof(self) -> int:
        return self.model.dof

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.description.joint_names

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
        return linear_params.parameters(q, self.model, self.structure)

    def applied_torque(self, tau: Array) -> Array:
        """What the joints apply of a command: saturated at their effort limits."""
        return limits.saturate(tau, self.effort_bounds)

    def step(self, x: Array, tau: Array, u_fluid: Array, dt: float) -> Array:
        """One RK4 step with the applied torque ``tau``, then the joint stops."""
        return limits.stop_at_limits(dynamics.step(x, tau, u_fluid, dt, self.model),
                                     self.stops)

    def urdf(self) -> str:
        """The arm as URDF (/robot_description): a URDF arm's own, with the plant's
        additions apart (urdf.robot_description)."""
        return robot_description(self.description)


PlantModel = PaperPlant | DescribedPlant
