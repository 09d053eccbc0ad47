"""Waves and currents (MODEL.md section 3; paper eq. 9).

Pure numpy. World frame: x, y horizontal, z up, free surface at z = 0, seabed at
z = -depth. Every function broadcasts over leading batch dimensions: ``points``
is ``(..., P, 3)`` and ``t`` a scalar or an array broadcastable to ``(...)``.

Parameters batch too: a float field of :class:`OceanParams` may hold an array of
shape ``(...)`` (one value per arm) and ``current`` one of shape ``(..., 3)``;
the results then carry that batch (see ``uw_arm_sim.scenario.stack_params``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
#: A parameter: one float, or an array of one value per arm of a batch.
FloatField = float | Array


@dataclass(frozen=True)
class OceanParams:
    """Constant parameters of the ocean; the defaults are the paper case."""

    current: tuple[float, float, float] | Array = (0.5, 0.0, 0.0)  #: u_c, m/s
    wave_amplitude: FloatField = 0.5  #: xi_a, m
    wave_length: FloatField = 10.0  #: L_w, m
    depth: FloatField = 5.0  #: h, m
    wave_heading: FloatField = 0.0  #: direction of travel from +x about z, rad
    g: FloatField = 9.8  #: m/s^2 (3.949 m/s needs 9.8)
    dispersion: str = "paper"  #: "paper" (shallow/deep rule) or "exact"

    def __post_init__(self) -> None:
        current = np.asarray(self.current, dtype=np.float64)
        if current.shape[-1:] != (3,) or not np.all(np.isfinite(current)):
            raise ValueError(f"current must be 3 finite numbers, got {self.current!r}")
        for name in ("wave_length", "depth", "g"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(value) & (value > 0.0)):
                raise ValueError(f"{name} must be finite and positive, got {value!r}")
        amplitude = np.asarray(self.wave_amplitude, dtype=np.float64)
        if not np.all(np.isfinite(amplitude) & (amplitude >= 0.0)):
            raise ValueError(f"wave_amplitude must be >= 0, got {self.wave_amplitude!r}")
        if self.dispersion not in ("paper", "exact"):
            raise ValueError(f"dispersion must be 'paper' or 'exact', got {self.dispersion!r}")
        if not np.all(np.isfinite(np.asarray(self.wave_heading, dtype=np.float64))):
            raise ValueError(f"wave_heading must be finite, got {self.wave_heading!r}")


def check_unbroken(p: OceanParams) -> None:
    """ValueError if the waves are past breaking, where linear theory has no wave.

    Height 2 xi_a at most L_w/7 (Michell's steepness limit) and 0.78 h
    (McCowan's depth limit). Not in __post_init__, so sweeps may map the edge.
    """
    height = 2.0 * np.asarray(p.wave_amplitude, dtype=np.float64)
    if not np.all(height <= np.asarray(p.wave_length) / 7.0):
        raise ValueError(f"wave_amplitude {p.wave_amplitude!r} breaks: the wave height must "
                         f"be <= wave_length/7 = {np.asarray(p.wave_length) / 7.0}")
    if not np.all(height <= 0.78 * np.asarray(p.depth)):
        raise ValueError(f"wave_amplitude {p.wave_amplitude!r} breaks in depth {p.depth!r}: "
                         "the wave height must be <= 0.78 depth")


def _value(field: ArrayLike) -> Array:
    return np.asarray(field, dtype=np.float64)


def _apply(f: Any, *args: Any) -> Any:
    """f(*args) for a numpy function f; a float when no argument is an array (one sea)."""
    out = f(*args)
    return out if isinstance(out, np.ndarray) else float(out)


def _per_point(field: Any) -> Any:
    """A parameter of shape (...) against points of shape (..., P): one more axis."""
    return np.asarray(field, dtype=np.float64)[..., None] if isinstance(field, np.ndarray) \
        else field


def wave_number(p: OceanParams) -> FloatField:
    """k = 2 pi / L_w, rad/m."""
    return 2.0 * np.pi / p.wave_length


def phase_speed(p: OceanParams) -> FloatField:
    """v_w, m/s: the paper's shallow/deep rule, or the exact dispersion relation."""
    k = wave_number(p)
    if p.dispersion == "exact":
        # omega^2 = g k tanh(k h)
        return _apply(np.sqrt, p.g * _apply(np.tanh, k * p.depth) / k)
    shallow = _apply(np.sqrt, p.g * p.depth)
    deep = _apply(np.sqrt, p.g * p.wave_length / (2.0 * np.pi))
    return _apply(np.where, p.depth < p.wave_length / 20.0, shallow, deep)


def angular_frequency(p: OceanParams) -> FloatField:
    """omega = v_w k, rad/s."""
    return phase_speed(p) * wave_number(p)


def wave_speed_amplitude(p: OceanParams, z: FloatField) -> FloatField:
    """Largest horizontal orbital speed at height z, m/s (on the seabed: u_wa)."""
    k = wave_number(p)
    return (
        p.wave_amplitude * angular_frequency(p) * _apply(np.cosh, k * (z + p.depth))
        / _apply(np.sinh, k * p.depth)
    )


def fluid_speed_bound(p: OceanParams, z: FloatField) -> FloatField:
    """V_f = |u_c| + largest wave speed at height z, m/s (the robust term's bound)."""
    current = _value(p.current)
    speed = _apply(np.sqrt, np.sum(current * current, axis=-1))
    return speed + wave_speed_amplitude(p, z)


def wave_velocity(points: ArrayLike, t: ArrayLike, p: OceanParams) -> Array:
    """Linear (Airy) orbital velocity (eq. 9, sinh in w), m/s, shape of ``points``."""
    x = np.asarray(points, dtype=np.float64)
    k, omega = _per_point(wave_number(p)), _per_point(angular_frequency(p))
    depth, heading = _per_point(p.depth), _per_point(p.wave_heading)
    cos_h, sin_h = _apply(np.cos, heading), _apply(np.sin, heading)
    along = x[..., 0] * cos_h + x[..., 1] * sin_h
    phase = k * along - omega * np.asarray(t, dtype=np.float64)[..., None]
    above_bed = k * (x[..., 2] + depth)
    scale = _per_point(p.wave_amplitude) * omega / _apply(np.sinh, k * depth)
    u = scale * np.cosh(above_bed) * np.cos(phase)
    out = np.empty(u.shape + (3,))
    out[..., 0], out[..., 1] = u * cos_h, u * sin_h
    out[..., 2] = scale * np.sinh(above_bed) * np.sin(phase)
    return out


def current_velocity(points: ArrayLike, t: ArrayLike, p: OceanParams) -> Array:
    """Uniform, steady current u_c, m/s, shape of ``points``."""
    x = np.asarray(points, dtype=np.float64)
    del t  # steady in the paper case
    current = _value(p.current)[..., None, :]
    out = np.empty(np.broadcast(x, current).shape)
    out[...] = current
    return out
