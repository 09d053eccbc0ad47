"""The joints' limits as a robot has them: effort saturation, joint stops, a trajectory's
check at start and the report of a run that crossed a velocity limit.

Pure numpy. The limits are the description's (``Link.position_limits``,
``velocity_limit``, ``effort_limit``: a URDF's ``<limit>``, or an arm file's); an arm
without them is untouched by every function here (the same arrays, no arithmetic).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model.arm import ArmDescription

Array = NDArray[np.float64]


def effort_bounds(desc: ArmDescription) -> Array | None:
    """|tau| each joint can apply, N m (inf: unlimited), (n,); None: no joint is limited."""
    if all(link.effort_limit is None for link in desc.links):
        return None
    return np.array([np.inf if link.effort_limit is None else link.effort_limit
                     for link in desc.links])


def saturate(tau: Array, bounds: Array | None) -> Array:
    """The torque the joints apply: tau clipped to +-bounds (tau itself for None)."""
    return tau if bounds is None else np.clip(tau, -bounds, bounds)


def hold_when_saturated(tau: Array, theta: Array, theta_next: Array,
                        bounds: Array | None) -> tuple[Array, Array]:
    """(the applied torque, the next estimates): the law's tau saturated, and its
    estimates held (theta, not theta_next) at a step where a joint saturates, so the
    adaptation does not integrate a tracking error the joints could not act on (no
    wind-up). Batched: the hold is per state (leading axes of tau)."""
    if bounds is None:
        return tau, theta_next
    applied = saturate(tau, bounds)
    hit = np.any(np.abs(tau) > bounds, axis=-1)
    return applied, np.where(hit[..., None], theta, theta_next)


def position_bounds(desc: ArmDescription) -> tuple[Array, Array] | None:
    """(lower, upper) of each joint, rad (-inf, inf: none); None: no joint is limited."""
    if all(link.position_limits is None for link in desc.links):
        return None
    lower = [-np.inf if link.position_limits is None else link.position_limits[0]
             for link in desc.links]
    upper = [np.inf if link.position_limits is None else link.position_limits[1]
             for link in desc.links]
    return np.array(lower), np.array(upper)


def stop_at_limits(x: Array, bounds: tuple[Array, Array] | None) -> Array:
    """The state after the joint stops: a joint past a position limit is put on it and
    its speed away from the range is taken (an inelastic stop); x itself for None."""
    if bounds is None:
        return x
    lower, upper = bounds
    n = len(lower)
    q, dq = x[..., :n], x[..., n:]
    below, above = q < lower, q > upper
    if not (np.any(below) or np.any(above)):
        return x
    q_out = np.clip(q, lower, upper)
    dq_out = np.where(below, np.maximum(dq, 0.0), np.where(above, np.minimum(dq, 0.0), dq))
    return np.concatenate((q_out, dq_out), axis=-1)


def trajectory_errors(desc: ArmDescription, q0: ArrayLike, amplitude: ArrayLike,
                      omega: float) -> list[str]:
    """What of qd = q0 + A (1 - cos(omega t)) exceeds a joint's limits: qd spans
    [q0, q0 + 2A], |dqd| reaches |A| omega (q0 empty: zeros). One sentence per joint
    and limit."""
    amplitude = np.asarray(amplitude, dtype=np.float64)
    q0 = np.asarray(q0, dtype=np.float64)
    q0 = q0 if q0.size else np.zeros(desc.dof)
    out = []
    names = desc.joint_names
    for i, link in enumerate(desc.links):
        lo, hi = sorted((float(q0[i]), float(q0[i] + 2.0 * amplitude[i])))
        if link.position_limits is not None:
            lower, upper = link.position_limits
            if lo < lower:
                out.append(f"joint '{names[i]}': desired position reaches {lo:.4g} rad, below "
                           f"its lower limit {lower:.4g} rad")
            if hi > upper:
                out.append(f"joint '{names[i]}': desired position reaches {hi:.4g} rad, above "
                           f"its upper limit {upper:.4g} rad")
        speed = abs(float(amplitude[i])) * abs(float(omega))
        if link.velocity_limit is not None and speed > link.velocity_limit:
            out.append(f"joint '{names[i]}': desired speed reaches {speed:.4g} rad/s "
                       f"(amplitude {float(amplitude[i]):.4g} rad x omega {float(omega):.4g} "
                       f"rad/s), above its velocity limit {link.velocity_limit:.4g} rad/s")
    return out


def check_trajectory(desc: ArmDescription, q0: ArrayLike, amplitude: ArrayLike,
                     omega: float) -> None:
    """ValueError naming each joint, limit and value the desired trajectory exceeds."""
    errors = trajectory_errors(desc, q0, amplitude, omega)
    if errors:
        raise ValueError("trajectory: " + "; ".join(errors))


@dataclass
class VelocityWatch:
    """The joints' speeds against their velocity limits over a run: when each joint first
    crossed its limit and by how much at most (mutable: the plant updates it each step)."""

    limits: Array  #: rad/s, inf where none, (n,)
    names: tuple[str, ...]
    first_s: Array = field(init=False)  #: s, nan: never crossed
    peak_excess: Array = field(init=False)  #: rad/s beyond the limit, at most
    peak_s: Array = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.limits)
        self.first_s = np.full(n, np.nan)
        self.peak_excess = np.zeros(n)
        self.peak_s = np.full(n, np.nan)

    @classmethod
    def of(cls, desc: ArmDescription) -> VelocityWatch | None:
        """The watch of an arm with a velocity limit; None for one without."""
        if all(link.velocity_limit is None for link in desc.links):
            return None
        return cls(np.array([np.inf if link.velocity_limit is None else link.velocity_limit
                             for link in desc.links]), desc.joint_names)

    def update(self, t: float, dq: Array) -> None:
        excess = np.abs(dq) - self.limits
        crossed = excess > 0.0
        if not np.any(crossed):
            return
        self.first_s = np.where(crossed & np.isnan(self.first_s), t, self.first_s)
        higher = excess > self.peak_excess
        self.peak_s = np.where(higher, t, self.peak_s)
        self.peak_excess = np.maximum(self.peak_excess, excess)

    def report(self) -> list[str]:
        """One line per joint that crossed its velocity limit."""
        return [f"joint '{self.names[i]}' crossed its velocity limit {self.limits[i]:.4g} "
                f"rad/s: first at t = {self.first_s[i]:.3f} s, by up to "
                f"{self.peak_excess[i]:.4g} rad/s (at t = {self.peak_s[i]:.3f} s)"
                for i in np.flatnonzero(~np.isnan(self.first_s))]
