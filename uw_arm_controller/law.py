"""The adaptive and robust control law (MODEL.md section 5; eq. 14, 22, 23, 26, 28, 34).

Pure numpy. Every function broadcasts over leading batch dimensions: ``q``,
``dq`` are ``(..., 2)``, ``a_hat`` is ``(..., 5)`` = (a1, a2, a3, b1, b2).
The controller knows the arm's geometry (L1, Lc1, Lc2), not its masses or drag.

Parameters batch too: ``K``, ``K_D``, ``Gamma`` and ``a_hat0`` may hold arrays of
shape ``(..., 2)`` / ``(..., 5)`` and the float fields arrays of shape ``(...)``,
one value per arm. The equations are written once, on components (parts), as in
:mod:`uw_arm_sim.model.paper_arm`.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model.paper_arm import (
    PAPER_ARM,
    ArmParams,
    FloatField,
    Matrix,
    Part,
    apply,
    components,
    cos,
    matvec,
    pack,
    pack_matrix,
    rmatvec,
    sin,
)
from uw_arm_sim.model.sea import OceanParams, fluid_speed_bound

Array = NDArray[np.float64]

MODES = ("adaptive_robust", "adaptive", "baseline")


def nominal_estimates(arm: ArmParams) -> tuple[FloatField, FloatField, FloatField, float, float]:
    """a^(0): the dry, nominal model, no added mass and no drag (MODEL.md 5)."""
    return (
        arm.m1 * arm.Lc1**2 + arm.m2 * (arm.L1**2 + arm.Lc2**2) + arm.I1 + arm.I2,
        arm.m2 * arm.Lc2**2 + arm.I2,
        arm.m2 * arm.L1 * arm.Lc2,
        0.0,
        0.0,
    )


_PAPER_A_HAT0 = tuple(float(v) for v in nominal_estimates(PAPER_ARM))


@dataclass(frozen=True)
class ControllerParams:
    """Gains and settings; the defaults are the paper case."""

    K: tuple[float, float] | Array = (10.0, 10.0)  #: diagonal of K, 1/s
    K_D: tuple[float, float] | Array = (50.0, 50.0)  #: diagonal of K_D, N m s/rad
    #: diagonal of Gamma, the adaptation gains of a1, a2, a3, b1, b2 (23)
    Gamma: tuple[float, float, float, float, float] | Array = (0.9, 0.2, 0.07, 120.0, 0.5)
    eps: FloatField = 0.01  #: boundary layer of the robust term (28), rad/s
    #: V_f = |u_c| + u_wa, m/s: the largest fluid speed at the arm (28)
    fluid_speed_bound: FloatField = float(fluid_speed_bound(OceanParams(), PAPER_ARM.base[2]))
    #: a^ at t = 0: the estimates of a1, a2, a3, b1, b2
    a_hat0: tuple[float, float, float, float, float] | Array = _PAPER_A_HAT0  # type: ignore[assignment]
    mode: str = "adaptive_robust"  #: "adaptive_robust", "adaptive" or "baseline"
    L1: FloatField = PAPER_ARM.L1  #: m
    Lc1: FloatField = PAPER_ARM.Lc1  #: m
    Lc2: FloatField = PAPER_ARM.Lc2  #: m

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        for name, size in (("K", 2), ("K_D", 2), ("Gamma", 5), ("a_hat0", 5)):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape[-1:] != (size,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be {size} finite numbers, got {value.tolist()}")
        for name in ("K", "K_D", "Gamma"):
            if not np.all(np.asarray(getattr(self, name), dtype=np.float64) > 0.0):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        eps = np.asarray(self.eps, dtype=np.float64)
        if not np.all((eps > 0.0) & np.isfinite(eps)):
            raise ValueError(f"eps must be positive, got {self.eps!r}")
        v_f = np.asarray(self.fluid_speed_bound, dtype=np.float64)
        if not np.all((v_f >= 0.0) & np.isfinite(v_f)):
            raise ValueError(f"fluid_speed_bound must be >= 0, got {self.fluid_speed_bound!r}")
        for name in ("L1", "Lc1", "Lc2"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all((value > 0.0) & np.isfinite(value)):
                raise ValueError(f"{name} must be finite and positive, got {value!r}")


def desired_trajectory(t: ArrayLike) -> tuple[Array, Array, Array]:
    """qd, dqd, ddqd at t (s): qd = (pi/6, pi/4) (1 - cos pi t), each (..., 2)."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    amplitude = np.array([np.pi / 6.0, np.pi / 4.0])
    w = np.pi
    return (
        amplitude * (1.0 - np.cos(w * t)),
        amplitude * w * np.sin(w * t),
        amplitude * w**2 * np.cos(w * t),
    )


def _link_speed_parts(c2: Part, dq1: Part, dq2: Part,
                      p: ControllerParams) -> tuple[tuple[Part, Part], Part]:
    """((v1, v2), lever): v1 = Lc1 dq1, v2 = lever dq1 + Lc2 dq2, lever = L1 c2 + Lc2."""
    lever = p.L1 * c2 + p.Lc2
    return (p.Lc1 * dq1, lever * dq1 + p.Lc2 * dq2), lever


def link_speeds(q: Array, dq: Array, p: ControllerParams) -> Array:
    """Measured cross-flow speeds v1 = Lc1 dq1, v2 = (L1 c2 + Lc2) dq1 + Lc2 dq2, (..., 2)."""
    c2 = cos(components(q)[1])
    dq1, dq2 = components(dq)
    return pack(_link_speed_parts(c2, dq1, dq2, p)[0], like=c2)


def _regressor_parts(c2: Part, s2: Part, dq: Sequence[Part], du: Sequence[Part],
                     ddu: Sequence[Part], p: ControllerParams) -> Matrix:
    """W(q, dq, u_r', u_r'') with W a = H u_r'' + C u_r' + D_m (eq. 22; MODEL.md 5)."""
    (v1, v2), lever = _link_speed_parts(c2, dq[0], dq[1], p)
    drag1, drag2 = v1 * abs(v1), v2 * abs(v2)
    row1 = (
        ddu[0],
        ddu[1],
        c2 * (2.0 * ddu[0] + ddu[1]) - s2 * (dq[1] * du[0] + (dq[0] + dq[1]) * du[1]),
        p.Lc1 * drag1,
        lever * drag2,
    )
    row2 = (None, ddu[0] + ddu[1], c2 * ddu[0] + s2 * dq[0] * du[0], None, p.Lc2 * drag2)
    return (row1, row2)


def regressor(q: ArrayLike, dq: ArrayLike, du_r: ArrayLike, ddu_r: ArrayLike,
              p: ControllerParams) -> Array:
    """W(q, dq, u_r', u_r'') with W a = H u_r'' + C u_r' + D_m (eq. 22), (..., 2, 5)."""
    q2 = components(q)[1]
    c2, s2 = cos(q2), sin(q2)
    rows = _regressor_parts(c2, s2, components(dq), components(du_r), components(ddu_r), p)
    return pack_matrix(rows, like=c2)


def _robust_parts(c2: Part, dq: Sequence[Part], s: Sequence[Part], b_hat: Sequence[Part],
                  p: ControllerParams) -> list[Part]:
    """R = -s / (||s|| + eps) rho, rho bounding ||D_wc|| (eq. 25, 28; MODEL.md 5)."""
    v_f = p.fluid_speed_bound
    (v1, v2), lever = _link_speed_parts(c2, dq[0], dq[1], p)
    g = [apply(np.maximum, b_i, 0.0) * (2.0 * abs(v_i) * v_f + v_f**2)
         for b_i, v_i in zip(b_hat, (v1, v2), strict=True)]
    rho = apply(np.hypot, p.Lc1 * g[0] + abs(lever) * g[1], p.Lc2 * g[1])
    norm_s = apply(np.sqrt, s[0] * s[0] + s[1] * s[1])
    gain = rho / (norm_s + p.eps)
    return [-s_i * gain for s_i in s]


def robust_term(q: Array, dq: Array, s: Array, a_hat: Array, p: ControllerParams) -> Array:
    """R = -s / (||s|| + eps) rho, rho bounding ||D_wc|| (eq. 25, 28; MODEL.md 5), (..., 2)."""
    c2 = cos(components(q)[1])
    r = _robust_parts(c2, components(dq), components(s), components(a_hat)[3:], p)
    return pack(r, like=c2)


def control(t: ArrayLike, q: ArrayLike, dq: ArrayLike, a_hat: ArrayLike,
            p: ControllerParams) -> tuple[Array, Array]:
    """tau (N m) and da^/dt at (t, q, dq) with the estimates a_hat (eq. 23, 26, 34).

    tau = W a^ - K_D s (+ R); da^/dt = -Gamma W^T s, zero for the baseline.
    """
    a_hat = np.asarray(a_hat, dtype=np.float64)
    q_parts, dq_parts = components(q, copy=False), components(dq)
    du_r, ddu_r, s_parts = _reference_parts(t, q_parts, dq_parts, p)
    c2, s2 = cos(q_parts[1]), sin(q_parts[1])
    a_parts = components(a_hat, copy=False)
    w = _regressor_parts(c2, s2, dq_parts, du_r, ddu_r, p)
    tau = [wa - k_d * s_i
           for wa, k_d, s_i in zip(matvec(w, a_parts), components(p.K_D, copy=False), s_parts,
                                   strict=True)]
    if p.mode == "adaptive_robust":
        r = _robust_parts(c2, dq_parts, s_parts, a_parts[3:], p)
        tau = [tau_i + r_i for tau_i, r_i in zip(tau, r, strict=True)]
    tau_out = pack(tau, like=c2)
    if p.mode == "baseline":
        return tau_out, np.zeros_like(a_hat)
    da_hat = [-gamma * wts
              for gamma, wts in zip(components(p.Gamma, copy=False), rmatvec(w, s_parts),
                                     strict=True)]
    return tau_out, pack(da_hat, like=c2)


def step(a_hat: ArrayLike, t: ArrayLike, q: ArrayLike, dq: ArrayLike, dt: float,
         p: ControllerParams) -> tuple[Array, Array]:
    """(tau_k, a^_{k+1}): the command at step k and the forward-Euler update (MODEL.md 6)."""
    tau, da_hat = control(t, q, dq, a_hat, p)
    return tau, np.asarray(a_hat, dtype=np.float64) + dt * da_hat


def _reference_parts(t: ArrayLike, q: Sequence[Part], dq: Sequence[Part],
                     p: ControllerParams) -> tuple[list[Part], list[Part], list[Part]]:
    """u_r' = dqd - K e, u_r'' = ddqd - K de and s = de + K e = dq - u_r' (eq. 14)."""
    qd, dqd, ddqd = (components(v) for v in desired_trajectory(t))
    gain = components(p.K, copy=False)
    du_r = [dqd[i] - gain[i] * (q[i] - qd[i]) for i in range(2)]
    ddu_r = [ddqd[i] - gain[i] * (dq[i] - dqd[i]) for i in range(2)]
    return du_r, ddu_r, [dq[i] - du_r[i] for i in range(2)]


def reference_velocities(t: ArrayLike, q: ArrayLike, dq: ArrayLike,
                         p: ControllerParams) -> tuple[Array, Array, Array]:
    """u_r' = dqd - K e, u_r'' = ddqd - K de and s = de + K e = dq - u_r' (eq. 14), (..., 2)."""
    du_r, ddu_r, s = _reference_parts(t, components(q), components(dq), p)
    return pack(du_r), pack(ddu_r), pack(s)
