"""What the controller node calls: the paper case's law, or the n-link law of a described arm.

ROS-free. Both offer the same two calls, so the node converts messages and calls one
of them without knowing which law it runs (as uw_arm_sim.plant.model does for the
plant); a live parameter change replaces ``params``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uw_arm_controller import law, nlink
from uw_arm_sim.model import linear_params
from uw_arm_sim.model.arm import ArmModel

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PaperLaw:
    """The paper case's law (uw_arm_controller.law, MODEL.md 5)."""

    params: law.ControllerParams

    def held(self, a_hat: Array, q: Array) -> Array:
        """The estimates the law runs on: a_hat (the paper case has no true_model)."""
        return a_hat

    def step(self, a_hat: Array, t: float, q: Array, dq: Array, dt: float,
             previous: tuple[Array, Array] | None = None) -> tuple[Array, Array]:
        """(tau_k, a^_{k+1}); the paper's update (23) has no use for ``previous``."""
        return law.step(a_hat, t, q, dq, dt, self.params)

    def desired(self, t: float) -> tuple[Array, Array]:
        """(qd, dqd) at t."""
        qd, dqd, _ = law.desired_trajectory(t)
        return qd, dqd


@dataclass(frozen=True)
class NLinkLaw:
    """The n-link law of a described arm (uw_arm_controller.nlink)."""

    model: ArmModel
    structure: linear_params.Structure
    params: nlink.NLinkControllerParams

    def held(self, a_hat: Array, q: Array) -> Array:
        """The estimates the law runs on at q: the arm's actual parameters in mode
        true_model (the controller's arm is the plant's), else a_hat."""
        return nlink.held_estimates(a_hat, q, self.model, self.structure, self.params)

    def step(self, a_hat: Array, t: float, q: Array, dq: Array, dt: float,
             previous: tuple[Array, Array] | None = None) -> tuple[Array, Array]:
        """(tau_k, theta^_{k+1}); ``previous`` = (dq_{k-1}, tau_{k-1}), the last step's
        joint speeds and applied torque (nlink.step's composite update)."""
        return nlink.step(a_hat, t, q, dq, dt, self.model, self.structure, self.params,
                          previous)

    def desired(self, t: float) -> tuple[Array, Array]:
        """(qd, dqd) at t."""
        qd, dqd, _ = nlink.desired_trajectory(t, self.params)
        return qd, dqd
