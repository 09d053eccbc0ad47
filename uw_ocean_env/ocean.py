"""Waves and currents (MODEL.md section 3; paper eq. 9).

Pure numpy. World frame: x, y horizontal, z up, free surface at z = 0, seabed at
z = -depth. Every function broadcasts over leading batch dimensions: ``points``
is ``(..., P, 3)`` and ``t`` a scalar or an array broadcastable to ``(...)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class OceanParams:
    """Constant parameters of the ocean; the defaults are the paper case."""

    current: tuple[float, float, float] = (0.5, 0.0, 0.0)  #: u_c, m/s
    wave_amplitude: float = 0.5  #: xi_a, m
    wave_length: float = 10.0  #: L_w, m
    depth: float = 5.0  #: h, m
    wave_heading: float = 0.0  #: direction of travel from +x about z, rad
    g: float = 9.8  #: m/s^2 (3.949 m/s needs 9.8)
    dispersion: str = "paper"  #: "paper" (shallow/deep rule) or "exact"

    def __post_init__(self) -> None:
        if len(self.current) != 3 or not all(math.isfinite(c) for c in self.current):
            raise ValueError(f"current must be 3 finite numbers, got {self.current!r}")
        for name in ("wave_length", "depth", "g"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and positive, got {value!r}")
        if not (math.isfinite(self.wave_amplitude) and self.wave_amplitude >= 0.0):
            raise ValueError(f"wave_amplitude must be >= 0, got {self.wave_amplitude!r}")
        if self.dispersion not in ("paper", "exact"):
            raise ValueError(f"dispersion must be 'paper' or 'exact', got {self.dispersion!r}")
        if not math.isfinite(self.wave_heading):
            raise ValueError(f"wave_heading must be finite, got {self.wave_heading!r}")


def wave_number(p: OceanParams) -> float:
    """k = 2 pi / L_w, rad/m."""
    return 2.0 * math.pi / p.wave_length


def phase_speed(p: OceanParams) -> float:
    """v_w, m/s: the paper's shallow/deep rule, or the exact dispersion relation."""
    k = wave_number(p)
    if p.dispersion == "exact":
        # omega^2 = g k tanh(k h)
        return math.sqrt(p.g * math.tanh(k * p.depth) / k)
    if p.depth < p.wave_length / 20.0:
        return math.sqrt(p.g * p.depth)
    return math.sqrt(p.g * p.wave_length / (2.0 * math.pi))


def angular_frequency(p: OceanParams) -> float:
    """omega = v_w k, rad/s."""
    return phase_speed(p) * wave_number(p)


def wave_speed_amplitude(p: OceanParams, z: float) -> float:
    """Largest horizontal orbital speed at height z, m/s (on the seabed: u_wa)."""
    k = wave_number(p)
    return (
        p.wave_amplitude * angular_frequency(p) * math.cosh(k * (z + p.depth))
        / math.sinh(k * p.depth)
    )


def fluid_speed_bound(p: OceanParams, z: float) -> float:
    """V_f = |u_c| + largest wave speed at height z, m/s (the robust term's bound)."""
    return math.hypot(*p.current) + wave_speed_amplitude(p, z)


def wave_velocity(points: ArrayLike, t: ArrayLike, p: OceanParams) -> Array:
    """Linear (Airy) orbital velocity (eq. 9, sinh in w), m/s, shape of ``points``."""
    x = np.asarray(points, dtype=np.float64)
    k = wave_number(p)
    omega = angular_frequency(p)
    heading = np.array([math.cos(p.wave_heading), math.sin(p.wave_heading)])
    along = x[..., :2] @ heading
    phase = k * along - omega * np.asarray(t, dtype=np.float64)[..., None]
    above_bed = k * (x[..., 2] + p.depth)
    scale = p.wave_amplitude * omega / math.sinh(k * p.depth)
    u = scale * np.cosh(above_bed) * np.cos(phase)
    w = scale * np.sinh(above_bed) * np.sin(phase)
    return np.stack((u * heading[0], u * heading[1], w), axis=-1)


def current_velocity(points: ArrayLike, t: ArrayLike, p: OceanParams) -> Array:
    """Uniform, steady current u_c, m/s, shape of ``points``."""
    x = np.asarray(points, dtype=np.float64)
    del t  # steady in the paper case
    return np.broadcast_to(np.asarray(p.current, dtype=np.float64), x.shape).copy()
