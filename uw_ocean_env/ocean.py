"""Waves and currents (MODEL.md section 3; paper eq. 9).

Pure numpy. World frame: x, y horizontal, z up, free surface at z = 0, seabed at
z = -depth. Every function broadcasts over leading batch dimensions: ``points``
is ``(..., P, 3)`` and ``t`` a scalar or an array broadcastable to ``(...)``.

Parameters batch too: a float field of :class:`OceanParams` may hold an array of
shape ``(...)`` (one value per arm) and ``current`` one of shape ``(..., 3)``;
the results then carry that batch (see ``uw_arm_sim.experiment.scenario.stack_params``).

The current is uniform in space. By default it is steady (the paper case); with
``current_time_constant`` and ``current_sigma`` both > 0 it is a first-order
Gauss-Markov process about its mean ``current`` (as UUV Simulator offers): the
pure step is :func:`current_next`, and :class:`CurrentProcess` holds its state
and its seeded noise over a run.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from uw_arm_sim.model.sea import (  # the sea's parameters: re-exported
    Array,
    FloatField,
    OceanParams,
    _apply,
    _per_point,
    _value,
    angular_frequency,
    check_unbroken,
    fluid_speed_bound,
    gauss_markov_on,
    phase_speed,
    wave_number,
    wave_speed_amplitude,
)

__all__ = [
    "Array",
    "CurrentProcess",
    "FloatField",
    "OceanParams",
    "angular_frequency",
    "check_unbroken",
    "current_next",
    "current_velocity",
    "fluid_speed_bound",
    "gauss_markov_on",
    "phase_speed",
    "uniform_current",
    "wave_number",
    "wave_speed_amplitude",
    "wave_velocity",
]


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
