"""The sea state as both sides know it: its parameters and the bounds they imply.

Pure numpy (MODEL.md section 3). :class:`OceanParams` holds the waves and the current
(the defaults are the paper case); :func:`fluid_speed_bound` is V_f, the largest fluid
speed at a height, which the robust term (28) needs. The ocean node simulates this sea
in time (``uw_ocean_env.ocean``); the controller only bounds it, so it reads this
module, not the ocean package.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model.text import plain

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
    #: tau_c, s: the Gauss-Markov current's time constant; 0 = steady (the paper case)
    current_time_constant: FloatField = 0.0
    #: stationary standard deviation of each axis of the current, m/s; 0 = steady
    current_sigma: FloatField = 0.0
    #: the current's speed clip, m/s; 0 = none (required > 0 when current_sigma > 0)
    current_max_speed: FloatField = 0.0
    current_seed: int = 0  #: seed of the current's noise (numpy default_rng)

    def __post_init__(self) -> None:
        current = np.asarray(self.current, dtype=np.float64)
        if current.shape[-1:] != (3,) or not np.all(np.isfinite(current)):
            raise ValueError(f"current must be 3 finite numbers, got {plain(self.current)}")
        for name in ("wave_length", "depth", "g"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(value) & (value > 0.0)):
                raise ValueError(f"{name} must be finite and positive, got {plain(value)}")
        amplitude = np.asarray(self.wave_amplitude, dtype=np.float64)
        if not np.all(np.isfinite(amplitude) & (amplitude >= 0.0)):
            raise ValueError(f"wave_amplitude must be >= 0, got {plain(self.wave_amplitude)}")
        if self.dispersion not in ("paper", "exact"):
            raise ValueError(f"dispersion must be 'paper' or 'exact', got {self.dispersion!r}")
        if not np.all(np.isfinite(np.asarray(self.wave_heading, dtype=np.float64))):
            raise ValueError(f"wave_heading must be finite, got {self.wave_heading!r}")
        for name in ("current_time_constant", "current_sigma", "current_max_speed"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(value) & (value >= 0.0)):
                raise ValueError(f"{name} must be finite and >= 0, "
                                 f"got {plain(getattr(self, name))}")
        seed = self.current_seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"current_seed must be an integer >= 0, got {plain(seed)}")
        sigma = np.asarray(self.current_sigma, dtype=np.float64)
        clip = np.asarray(self.current_max_speed, dtype=np.float64)
        if not np.all((sigma == 0.0) | (clip > 0.0)):
            raise ValueError("current_max_speed must be > 0 when current_sigma > 0 (it is the "
                             "robust term's bound on the current), "
                             f"got {plain(self.current_max_speed)}")
        speed = np.sqrt(np.sum(current * current, axis=-1))
        if not np.all((clip == 0.0) | (speed <= clip)):
            raise ValueError(f"current_max_speed {plain(self.current_max_speed)} must be >= "
                             f"the mean current's speed {plain(speed)} (or 0: no clip)")


def check_unbroken(p: OceanParams) -> None:
    """ValueError if the waves are past breaking, where linear theory has no wave.

    Height 2 xi_a at most L_w/7 (Michell's steepness limit) and 0.78 h
    (McCowan's depth limit). Not in __post_init__, so sweeps may map the edge.
    """
    height = 2.0 * np.asarray(p.wave_amplitude, dtype=np.float64)
    limit = np.asarray(p.wave_length, dtype=np.float64) / 7.0
    if not np.all(height <= limit):
        raise ValueError(f"wave_amplitude {plain(p.wave_amplitude)} breaks: the wave height "
                         f"2 wave_amplitude must be <= wave_length/7 = {plain(limit)}")
    if not np.all(height <= 0.78 * np.asarray(p.depth)):
        raise ValueError(f"wave_amplitude {plain(p.wave_amplitude)} breaks in depth "
                         f"{plain(p.depth)}: the wave height 2 wave_amplitude must be "
                         "<= 0.78 depth")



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
    """V_f = |u_c| + largest wave speed at height z, m/s (the robust term's bound).

    With the Gauss-Markov current on, |u_c| is replaced by the clip
    ``current_max_speed`` (required then), which the process never exceeds: a true
    bound, not a probabilistic one.
    """
    current = _value(p.current)
    speed = _apply(np.sqrt, np.sum(current * current, axis=-1))
    on = gauss_markov_on(p)
    if np.any(on):
        speed = _apply(np.where, on, p.current_max_speed, speed)
    return speed + wave_speed_amplitude(p, z)


def gauss_markov_on(p: OceanParams) -> bool | NDArray[np.bool_]:
    """Whether the current varies in time: tau_c > 0 and sigma > 0 (per arm of a batch)."""
    on = (_value(p.current_time_constant) > 0.0) & (_value(p.current_sigma) > 0.0)
    return on if on.ndim else bool(on)
