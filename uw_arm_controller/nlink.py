"""The adaptive and robust law for any described arm (paper eq. 14, 23, 25, 28).

Pure numpy. The regressor Y and the base parameters it is written on come from the
arm's structure (``uw_arm_sim.model.linear_params``, eq. 22); this module holds the law:
the gains, the desired trajectory, the reference, the robust bound (28) and the
update (23).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model import dynamics as dyn
from uw_arm_sim.model.arm import ArmDescription, ArmModel, cross3
from uw_arm_sim.model.arm_files import speed_bound
from uw_arm_sim.model.linear_params import Structure, regressor
from uw_arm_sim.model.sea import OceanParams

Array = NDArray[np.float64]

MODES = ("adaptive_robust", "adaptive", "baseline")

@dataclass(frozen=True)
class NLinkControllerParams:
    """Gains and the desired trajectory of the n-link law (one entry per joint)."""

    K: tuple[float, ...]  #: diagonal of K, 1/s
    K_D: tuple[float, ...]  #: diagonal of K_D, N m s/rad
    gamma_inertial: float = 0.5  #: adaptation gain of each base inertial parameter
    gamma_drag: float = 50.0  #: of each drag coefficient
    gamma_friction: float = 1.0  #: of each friction coefficient
    eps: float = 0.01  #: boundary layer of the robust term (28), rad/s
    fluid_speed_bound: float = 0.0  #: V_f, m/s: the largest fluid speed at the arm
    mode: str = "adaptive_robust"
    amplitude: tuple[float, ...] = ()  #: A: qd = q0 + A (1 - cos(omega t)), rad
    omega: float = np.pi  #: rad/s
    q0: tuple[float, ...] = ()  #: rad; () is zeros

    def __post_init__(self) -> None:
        # A field may hold an array with leading batch axes (one value per arm of a batch).
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        n = np.shape(self.K)[-1]
        for name in ("K_D", "amplitude") + (("q0",) if len(self.q0) else ()):
            if np.shape(getattr(self, name))[-1:] != (n,):
                raise ValueError(f"{name} must have {n} entries (one per joint), "
                                 f"got {getattr(self, name)!r}")
        for name in ("K", "K_D", "gamma_inertial", "gamma_drag", "gamma_friction", "eps"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all((value > 0.0) & np.isfinite(value)):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        v_f = np.asarray(self.fluid_speed_bound, dtype=np.float64)
        if not np.all((v_f >= 0.0) & np.isfinite(v_f)):
            raise ValueError(f"fluid_speed_bound must be >= 0, got {self.fluid_speed_bound!r}")
        for name in ("amplitude", "omega", "q0"):
            if not np.all(np.isfinite(np.asarray(getattr(self, name), dtype=np.float64))):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")


def gains(st: Structure, p: NLinkControllerParams) -> Array:
    """Gamma's diagonal: one gain per group of parameters."""
    n_fric = len(st.names) - st.n_base - st.n_drag
    groups = [np.asarray(g, dtype=np.float64)[..., None] * np.ones(k) for g, k in (
        (p.gamma_inertial, st.n_base), (p.gamma_drag, st.n_drag), (p.gamma_friction, n_fric))]
    batch = np.broadcast_shapes(*(g.shape[:-1] for g in groups))
    return np.concatenate([np.broadcast_to(g, batch + g.shape[-1:]) for g in groups], axis=-1)


def desired_trajectory(t: ArrayLike, p: NLinkControllerParams) -> tuple[Array, Array, Array]:
    """qd, dqd, ddqd at t (s): qd = q0 + A (1 - cos(omega t)), each (..., n)."""
    t = np.asarray(t, dtype=np.float64)[..., None]
    amp = np.asarray(p.amplitude, dtype=np.float64)
    q0 = np.asarray(p.q0 if len(p.q0) else (0.0,) * np.shape(p.K)[-1], dtype=np.float64)
    w = p.omega
    return (q0 + amp * (1.0 - np.cos(w * t)), amp * w * np.sin(w * t),
            amp * w * w * np.cos(w * t))


def reference(t: ArrayLike, q: Array, dq: Array,
              p: NLinkControllerParams) -> tuple[Array, Array, Array]:
    """u_r' = dqd - K e, u_r'' = ddqd - K de and s = dq - u_r' (eq. 14), (..., n)."""
    qd, dqd, ddqd = desired_trajectory(t, p)
    k = np.asarray(p.K, dtype=np.float64)
    du_r = dqd - k * (q - qd)
    ddu_r = ddqd - k * (dq - dqd)
    return du_r, ddu_r, dq - du_r


def robust_bound(q: Array, dq: Array, b_hat: Array, model: ArmModel,
                 fluid_speed_bound: ArrayLike) -> Array:
    """rho >= ||D_wc||, the drag that the water adds (eq. 25, 28), (...).

    Per hydro point p of link i: g_p = max(b^_i, 0) u_p (2 |v_p| V_f + V_f^2), with v_p
    the measured cross-flow and u_p its share of b; rho = || sum_p |J_p,k| g_p ||_k,
    J_p,k the cross-flow part of the point's velocity per unit dq_k.
    """
    fr = dyn.frames(q, model)
    hp = dyn.hydro(fr, dq, model, per_unit_b=True)
    x, axis = hp.position, hp.link_axis
    flow = dyn.cross_flow(hp.velocity, axis)
    speed = np.sqrt(np.einsum("...a,...a->...", flow, flow))
    v_f = np.asarray(fluid_speed_bound, dtype=np.float64)[..., None]  # per arm of a batch
    g = np.maximum(b_hat[..., model.link_of_point], 0.0) * hp.weight * (2.0 * speed * v_f + v_f**2)
    link = model.link_of_point
    a, p0 = fr.screw[..., :3], fr.origin
    # column k at point p: a_k x (x_p - p_k), for joints k <= link(p)
    lever = cross3(a[..., None, :, :], x[..., :, None, :] - p0[..., None, :, :])
    lever = dyn.cross_flow(lever, axis[..., :, None, :])
    moves = (np.arange(model.dof)[None, :] <= link[:, None]).astype(np.float64)
    col = np.sqrt(np.einsum("...pka,...pka->...pk", lever, lever)) * moves
    per_joint = np.einsum("...pk,...p->...k", col, g)
    return np.sqrt(np.einsum("...k,...k->...", per_joint, per_joint))


def control(t: ArrayLike, q: ArrayLike, dq: ArrayLike, theta_hat: ArrayLike, model: ArmModel,
            st: Structure, p: NLinkControllerParams) -> tuple[Array, Array]:
    """tau = Y theta^ - K_D s (+ R) and dtheta^/dt = -Gamma Y^T s (eq. 23, 26, 28)."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    du_r, ddu_r, s = reference(t, q, dq, p)
    y = regressor(q, dq, du_r, ddu_r, model, st)
    tau = np.einsum("...ij,...j->...i", y, theta_hat) - np.asarray(p.K_D) * s
    if p.mode == "adaptive_robust":
        b_hat = theta_hat[..., st.n_base:st.n_base + st.n_drag]
        rho = robust_bound(q, dq, b_hat, model, p.fluid_speed_bound)
        norm_s = np.sqrt(np.einsum("...i,...i->...", s, s))
        tau = tau - s * (rho / (norm_s + p.eps))[..., None]
    if p.mode == "baseline":
        return tau, np.zeros_like(theta_hat)
    return tau, -gains(st, p) * np.einsum("...ij,...i->...j", y, s)


def step(theta_hat: ArrayLike, t: ArrayLike, q: ArrayLike, dq: ArrayLike, dt: float,
         model: ArmModel, st: Structure, p: NLinkControllerParams) -> tuple[Array, Array]:
    """(tau_k, theta^_{k+1}): the command at step k and the forward-Euler update."""
    tau, d_theta = control(t, q, dq, theta_hat, model, st, p)
    return tau, np.asarray(theta_hat, dtype=np.float64) + dt * d_theta


def nlink_controller(values: dict[str, Any], desc: ArmDescription,
                     ocean: OceanParams) -> NLinkControllerParams:
    """The n-link law's parameters from a controller section; V_f derived if not given."""
    n = desc.dof
    defaults: dict[str, Any] = {"K": (10.0,) * n, "K_D": (50.0,) * n,
                                "amplitude": (0.5,) * n}
    known = {f.name for f in dataclasses.fields(NLinkControllerParams)}
    kwargs = dict(defaults)
    for name, value in values.items():
        if name in known:
            kwargs[name] = tuple(float(v) for v in value) if isinstance(value, list) else value
    if float(kwargs.get("fluid_speed_bound", 0.0)) <= 0.0:
        kwargs["fluid_speed_bound"] = speed_bound(desc, ocean)
    for name in ("gamma_inertial", "gamma_drag", "gamma_friction", "eps", "omega",
                 "fluid_speed_bound"):
        if name in kwargs:
            kwargs[name] = float(kwargs[name])
    return NLinkControllerParams(**kwargs)
