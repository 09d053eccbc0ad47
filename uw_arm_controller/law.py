"""The adaptive and robust control law (MODEL.md section 5; eq. 14, 22, 23, 26, 28, 34).

Pure numpy. Every function broadcasts over leading batch dimensions: ``q``,
``dq`` are ``(..., 2)``, ``a_hat`` is ``(..., 5)`` = (a1, a2, a3, b1, b2).
The controller knows the arm's geometry (L1, Lc1, Lc2), not its masses or drag.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.plant import PAPER_ARM, ArmParams
from uw_ocean_env.ocean import OceanParams, fluid_speed_bound

Array = NDArray[np.float64]

MODES = ("adaptive_robust", "adaptive", "baseline")


def nominal_estimates(arm: ArmParams) -> tuple[float, float, float, float, float]:
    """a^(0): the dry, nominal model, no added mass and no drag (MODEL.md 5)."""
    return (
        arm.m1 * arm.Lc1**2 + arm.m2 * (arm.L1**2 + arm.Lc2**2) + arm.I1 + arm.I2,
        arm.m2 * arm.Lc2**2 + arm.I2,
        arm.m2 * arm.L1 * arm.Lc2,
        0.0,
        0.0,
    )


@dataclass(frozen=True)
class ControllerParams:
    """Gains and settings; the defaults are the paper case."""

    K: tuple[float, float] = (10.0, 10.0)  #: diagonal of K, 1/s
    K_D: tuple[float, float] = (50.0, 50.0)  #: diagonal of K_D, N m s/rad
    Gamma: tuple[float, float, float, float, float] = (0.9, 0.2, 0.07, 120.0, 0.5)
    eps: float = 0.01  #: boundary layer of the robust term (28), rad/s
    #: V_f = |u_c| + u_wa, m/s: the largest fluid speed at the arm (28)
    fluid_speed_bound: float = fluid_speed_bound(OceanParams(), PAPER_ARM.base[2])
    a_hat0: tuple[float, float, float, float, float] = nominal_estimates(PAPER_ARM)
    mode: str = "adaptive_robust"  #: "adaptive_robust", "adaptive" or "baseline"
    L1: float = PAPER_ARM.L1  #: m
    Lc1: float = PAPER_ARM.Lc1  #: m
    Lc2: float = PAPER_ARM.Lc2  #: m

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name, size in (("K", 2), ("K_D", 2), ("Gamma", 5), ("a_hat0", 5)):
            value = getattr(self, name)
            if len(value) != size or not all(math.isfinite(v) for v in value):
                raise ValueError(f"{name} must be {size} finite numbers, got {value!r}")
        for name in ("K", "K_D", "Gamma"):
            if not all(v > 0.0 for v in getattr(self, name)):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not (self.eps > 0.0 and math.isfinite(self.eps)):
            raise ValueError(f"eps must be positive, got {self.eps!r}")
        if not (self.fluid_speed_bound >= 0.0 and math.isfinite(self.fluid_speed_bound)):
            raise ValueError(f"fluid_speed_bound must be >= 0, got {self.fluid_speed_bound!r}")


def desired_trajectory(t: ArrayLike) -> tuple[Array, Array, Array]:
    """qd, dqd, ddqd at t (s): qd = (pi/6, pi/4) (1 - cos pi t), each (..., 2)."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    amplitude = np.array([math.pi / 6.0, math.pi / 4.0])
    w = math.pi
    return (
        amplitude * (1.0 - np.cos(w * t)),
        amplitude * w * np.sin(w * t),
        amplitude * w**2 * np.cos(w * t),
    )


def link_speeds(q: Array, dq: Array, p: ControllerParams) -> Array:
    """Measured cross-flow speeds v1 = Lc1 dq1, v2 = (L1 c2 + Lc2) dq1 + Lc2 dq2, (..., 2)."""
    lever = p.L1 * np.cos(q[..., 1]) + p.Lc2
    return np.stack((p.Lc1 * dq[..., 0], lever * dq[..., 0] + p.Lc2 * dq[..., 1]), -1)


def regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
              p: ControllerParams) -> Array:
    """W(q, dq, u_r', u_r'') with W a = H u_r'' + C u_r' + D_m (eq. 22), (..., 2, 5)."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    du, ddu = np.asarray(du_r, dtype=np.float64), np.asarray(ddu_r, dtype=np.float64)
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    v = link_speeds(q, dq, p)
    drag = v * np.abs(v)
    lever = p.L1 * c2 + p.Lc2
    zero = np.zeros_like(c2)
    row1 = (
        ddu[..., 0],
        ddu[..., 1],
        c2 * (2.0 * ddu[..., 0] + ddu[..., 1])
        - s2 * (dq[..., 1] * du[..., 0] + (dq[..., 0] + dq[..., 1]) * du[..., 1]),
        p.Lc1 * drag[..., 0],
        lever * drag[..., 1],
    )
    row2 = (
        zero,
        ddu[..., 0] + ddu[..., 1],
        c2 * ddu[..., 0] + s2 * dq[..., 0] * du[..., 0],
        zero,
        p.Lc2 * drag[..., 1],
    )
    return np.stack((np.stack(row1, -1), np.stack(row2, -1)), -2)


def robust_term(q: Array, dq: Array, s: Array, a_hat: Array, p: ControllerParams) -> Array:
    """R = -s / (||s|| + eps) rho, rho bounding ||D_wc|| (eq. 25, 28; MODEL.md 5), (..., 2)."""
    v_f = p.fluid_speed_bound
    g = np.maximum(a_hat[..., 3:], 0.0) * (2.0 * np.abs(link_speeds(q, dq, p)) * v_f + v_f**2)
    lever = np.abs(p.L1 * np.cos(q[..., 1]) + p.Lc2)
    rho = np.hypot(p.Lc1 * g[..., 0] + lever * g[..., 1], p.Lc2 * g[..., 1])
    norm_s = np.sqrt(np.sum(s * s, axis=-1))
    return -s * (rho / (norm_s + p.eps))[..., None]


def control(t: ArrayLike, q: ArrayLike, dq: ArrayLike, a_hat: ArrayLike,
            p: ControllerParams) -> tuple[Array, Array]:
    """tau (N m) and da^/dt at (t, q, dq) with the estimates a_hat (eq. 23, 26, 34).

    tau = W a^ - K_D s (+ R); da^/dt = -Gamma W^T s, zero for the baseline.
    """
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    a_hat = np.asarray(a_hat, dtype=np.float64)
    du_r, ddu_r, s = reference_velocities(t, q, dq, p)
    w = regressor(q, dq, du_r, ddu_r, p)
    tau = (w @ a_hat[..., None])[..., 0] - np.asarray(p.K_D) * s
    if p.mode == "adaptive_robust":
        tau = tau + robust_term(q, dq, s, a_hat, p)
    if p.mode == "baseline":
        return tau, np.zeros_like(a_hat)
    da_hat = -np.asarray(p.Gamma) * (np.swapaxes(w, -1, -2) @ s[..., None])[..., 0]
    return tau, da_hat


def step(a_hat: ArrayLike, t: ArrayLike, q: ArrayLike, dq: ArrayLike, dt: float,
         p: ControllerParams) -> tuple[Array, Array]:
    """(tau_k, a^_{k+1}): the command at step k and the forward-Euler update (MODEL.md 6)."""
    tau, da_hat = control(t, q, dq, a_hat, p)
    return tau, np.asarray(a_hat, dtype=np.float64) + dt * da_hat


def reference_velocities(t: ArrayLike, q: ArrayLike, dq: ArrayLike,
                         p: ControllerParams) -> tuple[Array, Array, Array]:
    """u_r' = dqd - K e, u_r'' = ddqd - K de and s = de + K e = dq - u_r' (eq. 14), (..., 2)."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    qd, dqd, ddqd = desired_trajectory(t)
    gain = np.asarray(p.K)
    du_r = dqd - gain * (q - qd)
    ddu_r = ddqd - gain * (dq - dqd)
    return du_r, ddu_r, dq - du_r
