"""What the plant does when time, peers or the state misbehave. ROS-free."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uw_arm_sim.plant.staleness import MAX_COMMAND_AGE

TIMINGS = ("lockstep", "realtime")
SAFE_ACTIONS = ("zero_torque", "brake")
ON_PEER_LOSS = ("stop", "resume")


@dataclass(frozen=True)
class SupervisionParams:
    """The plant's timing, timeouts, safe action and limits."""

    timing: str = "lockstep"  #: "lockstep" (wait for every peer) or "realtime"
    #: sim s per wall s, in realtime timing and under a lockstep run's safe action
    real_time_factor: float = 1.0
    peer_timeout: float = 2.0  #: s of wall time to wait for a step's answers (lockstep)
    #: s of wall time to wait for step 0's answers, in either timing: a peer's reader may
    #: still be matching the plant's writer then, and Fast DDS resends a lost discovery
    #: message only a second later
    start_timeout: float = 10.0
    #: steps: the most a command may be applied after the state it answered (realtime);
    #: past it the step takes the safe action (the paper law's delay margin: CONTRACT.md)
    max_command_age: int = MAX_COMMAND_AGE
    safe_action: str = "brake"  #: "zero_torque" or "brake" (tau = -brake_gain dq)
    brake_gain: float = 20.0  #: N m s/rad
    #: "stop" after safe_duration, or "resume" when a lost controller returns
    on_peer_loss: str = "stop"
    safe_duration: float = 1.0  #: s of sim time under the safe action before a stop
    max_joint_speed: float = 20.0  #: rad/s; beyond it the run stops as diverged
    max_torque: float = 1e4  #: N m; a larger command is refused as absurd
    max_fluid_speed: float = 50.0  #: m/s; a larger water velocity is refused as absurd

    def __post_init__(self) -> None:
        for name, allowed in (("timing", TIMINGS), ("safe_action", SAFE_ACTIONS),
                              ("on_peer_loss", ON_PEER_LOSS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("real_time_factor", "peer_timeout", "start_timeout", "max_joint_speed",
                     "max_torque", "max_fluid_speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and positive, got {value!r}")
        if isinstance(self.max_command_age, bool) or not isinstance(self.max_command_age, int) \
                or self.max_command_age < 0:
            raise ValueError(f"max_command_age must be a whole number of steps >= 0, got "
                             f"{self.max_command_age!r}")
        for name in ("brake_gain", "safe_duration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def answer_timeout(k: int, p: SupervisionParams) -> float:
    """s of wall time step k's answers may take: start_timeout for step 0, else
    peer_timeout."""
    return p.start_timeout if k == 0 else p.peer_timeout


def safe_torque(dq: NDArray[np.float64], p: SupervisionParams) -> NDArray[np.float64]:
    """The safe action's torque, N m: zero, or a viscous brake -brake_gain dq."""
    if p.safe_action == "zero_torque":
        return np.zeros_like(dq)
    return -p.brake_gain * np.asarray(dq, dtype=np.float64)
