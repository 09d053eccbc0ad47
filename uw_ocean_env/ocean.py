"""Waves and currents (MODEL.md section 3; paper eq. 9).

Pure numpy. World frame: x, y horizontal, z up, free surface at z = 0, seabed at
z = -depth. Every function broadcasts over leading batch dimensions: ``points``
is ``(..., P, 3)`` and ``t`` a scalar or an array broadcastable to ``(...)``.

Parameters batch too: a float field of :class:`OceanParams` may hold an array of
shape ``(...)`` (one value per arm) and ``current`` one of shape ``(..., 3)``;
the results then carry that batch (see ``uw_arm_sim.scenario.stack_params``).

The current is uniform in space. By default it is steady (the paper case); with
``current_time_constant`` and ``current_sigma`` both > 0 it is a first-order
Gauss-Markov process about its mean ``current`` (as UUV Simulator offers): the
pure step is :func:`current_next`, and :class:`CurrentProcess` holds its state
and its seeded noise over a run.
"""
from __future__ import annotations

import math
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
        for name in ("current_time_constant", "current_sigma", "current_max_speed"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(value) & (value >= 0.0)):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        seed = self.current_seed
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"current_seed must be an integer >= 0, got {seed!r}")
        sigma = np.asarray(self.current_sigma, dtype=np.float64)
        clip = np.asarray(self.current_max_speed, dtype=np.float64)
        if not np.all((sigma == 0.0) | (clip > 0.0)):
            raise ValueError("current_max_speed must be > 0 when current_sigma > 0 (it is the "
                             "robust term's bound on the current), "
                             f"got {self.current_max_speed!r}")
        speed = np.sqrt(np.sum(current * current, axis=-1))
        if not np.all((clip == 0.0) | (speed <= clip)):
            raise ValueError(f"current_max_speed {self.current_max_speed!r} must be >= the mean "
                             f"current's speed {speed!r} (or 0: no clip)")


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
    """Uniform, steady current u_c, m/s, shape of ``points`` (the Gauss-Markov mean)."""
    del t  # steady in the paper case
    return uniform_current(points, p.current)


def uniform_current(points: ArrayLike, u: ArrayLike) -> Array:
    """The current u (..., 3) at every one of the points (..., P, 3), m/s."""
    x = np.asarray(points, dtype=np.float64)
    current = _value(u)[..., None, :]
    out = np.empty(np.broadcast(x, current).shape)
    out[...] = current
    return out


def gauss_markov_on(p: OceanParams) -> bool | NDArray[np.bool_]:
    """Whether the current varies in time: tau_c > 0 and sigma > 0 (per arm of a batch)."""
    on = (_value(p.current_time_constant) > 0.0) & (_value(p.current_sigma) > 0.0)
    return on if on.ndim else bool(on)


def current_next(u_c: ArrayLike, w: ArrayLike, dt: float, p: OceanParams) -> Array:
    """u_{k+1} of the Gauss-Markov current, exactly discretized over dt (s), m/s, (..., 3).

    u_{k+1} = mean + e^{-dt/tau} (u_k - mean) + sigma sqrt(1 - e^{-2 dt/tau}) w_k with
    w_k standard normal (..., 3), then scaled back to ``current_max_speed`` if faster
    (the clip acts on the state, as in UUV Simulator). Where the current is steady
    (tau_c = 0 or sigma = 0) it is the mean, exactly.
    """
    mean = _value(p.current)
    u = np.asarray(u_c, dtype=np.float64)
    on = np.asarray(gauss_markov_on(p))[..., None]
    tau = np.where(on, _value(p.current_time_constant)[..., None], 1.0)
    sigma = _value(p.current_sigma)[..., None]
    decay = np.exp(-dt / tau)
    spread = sigma * np.sqrt(-np.expm1(-2.0 * dt / tau))  # 1 - e^{-2 dt/tau}, to roundoff
    nxt = mean + decay * (u - mean) + spread * np.asarray(w, dtype=np.float64)
    clip = _value(p.current_max_speed)[..., None]
    speed = np.sqrt(np.sum(nxt * nxt, axis=-1, keepdims=True))
    too_fast = (clip > 0.0) & (speed > clip)
    scale = np.divide(clip, speed, out=np.ones(np.broadcast_shapes(clip.shape, speed.shape)),
                      where=too_fast)
    return np.where(on, nxt * scale, np.broadcast_to(mean, nxt.shape))


class CurrentProcess:
    """The current of one run (or one batch of arms) step by step: state plus seeded noise.

    The current at step k is the state after k calls of :meth:`advance` (state 0 =
    the mean); it is uniform in space. The noise is
    ``default_rng(current_seed).standard_normal(state shape)`` per advance, drawn only
    while the current varies; a batch draws one independent path per arm from the one
    seed, so an arm of a batch is not the single run with that seed (a batch of shape
    () is). :meth:`set_params` takes live changes without restarting the process.
    """

    def __init__(self, p: OceanParams, shape: tuple[int, ...] = ()) -> None:
        self.shape = tuple(shape)  #: the batch shape asked for (the params may add to it)
        self.rng = np.random.default_rng(p.current_seed)
        self.steps = 0  #: advances so far
        self._use(p)
        self.state = self._mean_now

    def _use(self, p: OceanParams) -> None:
        self.params = p
        self._varies = bool(np.any(gauss_markov_on(p)))
        self._mean_now = self._mean(p)

    def _mean(self, p: OceanParams) -> Array:
        shape = np.broadcast_shapes(self.shape, _value(p.current).shape[:-1],
                                    *(_value(getattr(p, name)).shape for name in (
                                        "current_time_constant", "current_sigma",
                                        "current_max_speed")))
        return np.broadcast_to(_value(p.current), shape + (3,))

    def value(self) -> Array:
        """The current now, (..., 3), m/s (read-only)."""
        return self.state

    def advance(self, dt: float) -> Array:
        """Step the current over dt >= 0 s (0: no step, no draw); the new value."""
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        if dt == 0.0:
            return self.state
        self.steps += 1
        if self._varies:
            w = self.rng.standard_normal(self.state.shape)
            self.state = current_next(self.state, w, dt, self.params)
            self.state.flags.writeable = False
        else:
            self.state = self._mean_now
        return self.state

    def set_params(self, p: OceanParams) -> None:
        """New parameters, from the next advance on; nothing restarts.

        The state keeps its value (before the first advance it is the new mean);
        the new mean, tau_c, sigma and clip act from the next step on, and a new
        ``current_seed`` restarts the noise stream from that seed.
        """
        if p.current_seed != self.params.current_seed:
            self.rng = np.random.default_rng(p.current_seed)
        self._use(p)
        if self.steps == 0:
            self.state = self._mean_now
        else:
            self.state = np.broadcast_to(self.state, self._mean_now.shape)
