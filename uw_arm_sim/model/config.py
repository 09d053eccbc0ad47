"""What a parameters file sets that every node shares: the run, and where shipped files are.

ROS-free. :class:`RunParams` is the run (the RK4 step and its count, the initial state);
:func:`coerce_fields` builds any parameter dataclass from a node's section of a ROS 2
parameters file (or from ROS parameter values), so each default is written once, in its
dataclass.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from uw_arm_sim.model.text import plain

T = TypeVar("T")

#: Where shipped scenarios live: the source tree, else the install's share/.
CONFIG_DIRS = (
    Path(__file__).resolve().parents[2] / "config",
    Path(sys.prefix) / "share" / "uw_arm" / "config",
)


@dataclass(frozen=True)
class RunParams:
    """The plant's run settings."""

    dt: float = 0.001  #: s, the RK4 step
    steps: int = 3000  #: N: steps k = 0..N are published
    initial_q: tuple[float, ...] = (0.0, 0.0)  #: rad, one per joint
    initial_dq: tuple[float, ...] = (0.0, 0.0)  #: rad/s

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and 0.0 < self.dt <= 0.1):
            raise ValueError(f"dt must be in (0, 0.1] s, got {plain(self.dt)}")
        if round(self.dt * 1e9) != self.dt * 1e9:
            raise ValueError(f"dt must be a whole number of nanoseconds, got {plain(self.dt)}")
        if self.steps < 0:
            raise ValueError(f"steps must be >= 0, got {plain(self.steps)}")

    @property
    def dt_ns(self) -> int:
        return round(self.dt * 1e9)


def coerce_fields(cls: type[T], values: dict[str, Any]) -> T:
    """Build dataclass ``cls`` from ``values`` (lists become tuples); unknown keys are ignored."""
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name not in values:
            continue
        value = values[f.name]
        default = getattr(cls(), f.name)
        if isinstance(default, tuple):
            value = tuple(float(v) for v in value)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{f.name} must be true or false, got {plain(value)}")
        elif isinstance(default, int):
            if isinstance(value, bool) or int(value) != value:
                raise ValueError(f"{f.name} must be an integer, got {plain(value)}")
            value = int(value)
        elif isinstance(default, float):
            value = float(value)
        kwargs[f.name] = value
    return cls(**kwargs)
