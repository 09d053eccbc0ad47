"""The adaptive and robust law for any described arm (paper eq. 14, 23, 25, 28).

Pure numpy. The regressor Y and the base parameters it is written on come from the
arm's structure (``uw_arm_sim.model.linear_params``, eq. 22); this module holds the law:
the gains, the desired trajectory, the reference, the robust bound (28) and the
update (23).

Two generalizations of the paper's gains, both within Slotine and Li's argument (any
bounded positive-definite K_D(t), any constant positive-definite Gamma):
K_D(q) = diag(K_D) + lambda H0(q), with H0 the nominal (dry) arm's inertia, and a
diagonal Gamma with one gain per parameter (its group's gain times its scale).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model import dynamics as dyn
from uw_arm_sim.model import kernels, linear_params
from uw_arm_sim.model.arm import ArmDescription, ArmModel, cross3
from uw_arm_sim.model.arm_files import arm_model, speed_bound
from uw_arm_sim.model.linear_params import Structure, reference_regressor, regressor
from uw_arm_sim.model.sea import OceanParams

Array = NDArray[np.float64]

#: ``true_model``: the estimates held at the plant's actual parameters (the caller puts
#: them in, :func:`held_estimates`), with the robust term: the floor of the others.
MODES = ("adaptive_robust", "adaptive", "baseline", "true_model")

@dataclass(frozen=True)
class NLinkControllerParams:
    """Gains and the desired trajectory of the n-link law (one entry per joint)."""

    K: tuple[float, ...]  #: diagonal of K, 1/s
    K_D: tuple[float, ...]  #: constant diagonal part of K_D(q), N m s/rad
    #: lambda, 1/s: K_D(q) = diag(K_D) + lambda H0(q), H0 the nominal (dry) arm's inertia
    damping_rate: float = 0.0
    gamma_inertial: float = 0.5  #: adaptation gain of each base inertial parameter
    gamma_drag: float = 50.0  #: of each drag coefficient
    gamma_friction: float = 1.0  #: of each friction coefficient
    #: per estimated parameter, the factor on its group's gain; () is 1 for every one
    gamma_scale: tuple[float, ...] = ()
    #: per estimated parameter, the box the update is projected on; () is unbounded
    theta_min: tuple[float, ...] = ()
    theta_max: tuple[float, ...] = ()
    #: kappa, s^2: the weight of the torque-prediction error in the composite update
    #: (:func:`refine`); 0 is the gradient on s alone (23)
    prediction_gain: float = 0.0
    #: the band [min, max] that every eigenvalue of H0(q)^-1 H^(q) is held in (the
    #: inertia projection of :func:`refine`); 0 and inf: none
    inertia_ratio_min: float = 0.0
    inertia_ratio_max: float = np.inf
    eps: float = 0.01  #: boundary layer of the robust term (28), rad/s
    fluid_speed_bound: float = 0.0  #: V_f, m/s: the largest fluid speed at the arm
    mode: str = "adaptive_robust"
    amplitude: tuple[float, ...] = ()  #: A: qd = q0 + A (1 - cos(omega t)), rad
    omega: float = np.pi  #: rad/s
    q0: tuple[float, ...] = ()  #: rad; () is zeros

    def __post_init__(self) -> None:
        # A field may hold an array with leading batch axes (one value per arm of a batch).
        # mode too: an array of modes runs them side by side (one per arm of a batch).
        if not np.all(np.isin(np.asarray(self.mode), MODES)):
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        n = np.shape(self.K)[-1]
        for name in ("K_D", "amplitude") + (("q0",) if len(self.q0) else ()):
            if np.shape(getattr(self, name))[-1:] != (n,):
                raise ValueError(f"{name} must have {n} entries (one per joint), "
                                 f"got {getattr(self, name)!r}")
        for name in ("K", "gamma_inertial", "gamma_drag", "gamma_friction", "gamma_scale",
                     "eps"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all((value > 0.0) & np.isfinite(value)):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("K_D", "damping_rate", "prediction_gain"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all((value >= 0.0) & np.isfinite(value)):
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not np.all((np.min(np.asarray(self.K_D, dtype=np.float64), axis=-1) > 0.0)
                      | (np.asarray(self.damping_rate, dtype=np.float64) > 0.0)):
            raise ValueError(f"K_D(q) must be positive definite: K_D > 0 on every joint or "
                             f"damping_rate > 0, got K_D={self.K_D!r}, "
                             f"damping_rate={self.damping_rate!r}")
        v_f = np.asarray(self.fluid_speed_bound, dtype=np.float64)
        if not np.all((v_f >= 0.0) & np.isfinite(v_f)):
            raise ValueError(f"fluid_speed_bound must be >= 0, got {self.fluid_speed_bound!r}")
        for name in ("amplitude", "omega", "q0"):
            if not np.all(np.isfinite(np.asarray(getattr(self, name), dtype=np.float64))):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        r_min = np.asarray(self.inertia_ratio_min, dtype=np.float64)
        r_max = np.asarray(self.inertia_ratio_max, dtype=np.float64)
        if not np.all((r_min >= 0.0) & (r_min < 1.0) & (r_max > 1.0)):
            raise ValueError(f"inertia_ratio_min must be in [0, 1) and inertia_ratio_max "
                             f"above 1 (the nominal H0 inside the band), got "
                             f"{self.inertia_ratio_min!r}, {self.inertia_ratio_max!r}")
        lo = np.asarray(self.theta_min, dtype=np.float64)
        hi = np.asarray(self.theta_max, dtype=np.float64)
        if lo.shape != hi.shape or np.any(np.isnan(lo)) or np.any(np.isnan(hi)) \
                or np.any(lo > hi):
            raise ValueError(f"theta_min and theta_max must be as long as each other, with "
                             f"theta_min <= theta_max, got {self.theta_min!r}, "
                             f"{self.theta_max!r}")


def gains(st: Structure, p: NLinkControllerParams) -> Array:
    """Gamma's diagonal: each parameter's group gain times its ``gamma_scale``."""
    n_fric = len(st.names) - st.n_base - st.n_drag
    groups = [np.asarray(g, dtype=np.float64)[..., None] * np.ones(k) for g, k in (
        (p.gamma_inertial, st.n_base), (p.gamma_drag, st.n_drag), (p.gamma_friction, n_fric))]
    batch = np.broadcast_shapes(*(g.shape[:-1] for g in groups))
    out = np.concatenate([np.broadcast_to(g, batch + g.shape[-1:]) for g in groups], axis=-1)
    if np.shape(p.gamma_scale)[-1:] == (0,):
        return out
    check_scale(st, p.gamma_scale)
    return out * np.asarray(p.gamma_scale, dtype=np.float64)


def check_scale(st: Structure, gamma_scale: ArrayLike, name: str = "gamma_scale") -> None:
    """ValueError unless ``gamma_scale`` (or the field ``name``) is () or one entry per
    estimated parameter."""
    if np.shape(gamma_scale)[-1:] not in ((0,), (len(st.names),)):
        raise ValueError(f"{name} must have {len(st.names)} entries (one per estimated "
                         f"parameter) or none, got {np.shape(gamma_scale)[-1]}")


def nominal_inertia(q: ArrayLike, model: ArmModel) -> Array:
    """H0(q): the inertia of the nominal arm, its rigid bodies only (no added mass),
    (..., n, n), kg m^2; numpy (the compiled law computes it in its kernel)."""
    dry = dataclasses.replace(model, added_inertia=np.zeros_like(model.added_inertia))
    return dyn.inertia(q, dry)


def held_estimates(theta_hat: ArrayLike, q: ArrayLike, true_model: ArmModel, st: Structure,
                   p: NLinkControllerParams) -> Array:
    """The estimates the law runs on at q: theta^, or the true arm's parameters at q
    (``linear_params.parameters``) where the mode is ``true_model``."""
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    held = np.asarray(p.mode) == "true_model"
    if not np.any(held):
        return theta_hat
    return np.where(held[..., None], linear_params.parameters(q, true_model, st), theta_hat)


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
    """rho >= ||D_wc|| (eq. 25, 28), (...): compiled
    (:func:`uw_arm_sim.model.kernels.robust_bound`), the equations of
    :func:`reference_robust_bound`, one state at a time."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    b_hat = np.asarray(b_hat, dtype=np.float64)
    v_f = np.asarray(fluid_speed_bound, dtype=np.float64)
    n = model.dof
    batch = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], b_hat.shape[:-1], v_f.shape)

    def flat(a: Array, shape: tuple[int, ...]) -> Array:
        return kernels.arg(np.broadcast_to(a, batch + shape)).reshape((-1,) + shape)

    out = np.empty(batch)
    kernels.robust_bound(flat(q, (n,)), flat(dq, (n,)), flat(b_hat, (n,)), flat(v_f, ()),
                         kernels.packed(model), out.reshape(-1))
    return out


def reference_robust_bound(q: Array, dq: Array, b_hat: Array, model: ArmModel,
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
    """tau = Y theta^ - K_D(q) s (+ R) and dtheta^/dt = -Gamma Y^T s (eq. 23, 26, 28),
    K_D(q) = diag(K_D) + lambda H0(q).

    Compiled (:func:`uw_arm_sim.model.kernels.control`): the equations of
    :func:`reference_control`, one arm at a time.
    """
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    n, n_params = model.dof, len(st.names)
    one = _one_arm(st, p, n) if q.ndim == 1 and dq.ndim == 1 and theta_hat.ndim == 1 \
        and t.ndim == 0 else None
    if one is not None:  # one arm, its parameters prepared once: (1, ...) views
        batch: tuple[int, ...] = ()
        vec = [kernels.arg(q).reshape(1, n), kernels.arg(dq).reshape(1, n),
               *one[:4]]
        sca = [kernels.arg(t).reshape(1), *one[4:8]]
        theta, gamma = kernels.arg(theta_hat).reshape(1, n_params), one[8]
        codes = np.full(1, kernels.MODE_CODES[str(p.mode)], dtype=np.int64)
    else:
        q0 = p.q0 if len(p.q0) else np.zeros(n)
        vectors = (q, dq, p.K, p.K_D, p.amplitude, q0)
        scalars = (t, p.omega, p.eps, p.fluid_speed_bound, p.damping_rate)
        gamma_b = gains(st, p)
        mode_codes = np.vectorize(kernels.MODE_CODES.__getitem__, otypes=[np.int64])(
            np.asarray(p.mode))
        batch = np.broadcast_shapes(*(np.shape(v)[:-1] for v in vectors),
                                    *(np.shape(v) for v in scalars), theta_hat.shape[:-1],
                                    gamma_b.shape[:-1], mode_codes.shape)

        def flat(a: ArrayLike, shape: tuple[int, ...]) -> Array:
            return kernels.arg(np.broadcast_to(np.asarray(a, dtype=np.float64),
                                                        batch + shape)).reshape((-1,) + shape)

        vec = [flat(v, (n,)) for v in vectors]
        sca = [flat(v, ()) for v in scalars]
        theta, gamma = flat(theta_hat, (n_params,)), flat(gamma_b, (n_params,))
        codes = kernels.arg(np.broadcast_to(mode_codes, batch).reshape(-1), np.int64)
    tau, d_theta = np.empty(batch + (n,)), np.empty(batch + (n_params,))
    kernels.control(sca[0], vec[0], vec[1], theta, vec[2], vec[3], sca[4], vec[4], vec[5],
                    sca[1], sca[2], sca[3], gamma, codes, _columns(st),
                    st.n_base, st.n_drag, int(st.fold.shape[1]), kernels.packed(model),
                    tau.reshape(-1, n), d_theta.reshape(-1, n_params))
    return tau, d_theta


_ONE_ARM: dict[int, tuple[Structure, NLinkControllerParams, tuple[Array, ...] | None]] = {}


def _one_arm(st: Structure, p: NLinkControllerParams, n: int) -> tuple[Array, ...] | None:
    """The law's parameters as the kernel takes them for one arm, K, K_D, A, q0 (1, n),
    omega, eps, V_f, lambda (1,), Gamma (1, n_params); None if a field holds a batch."""
    key = id(p) ^ (id(st) << 1)
    hit = _ONE_ARM.get(key)
    if hit is not None and hit[0] is st and hit[1] is p:
        return hit[2]
    vectors = (p.K, p.K_D, p.amplitude, p.q0 if len(p.q0) else np.zeros(n))
    scalars = (p.omega, p.eps, p.fluid_speed_bound, p.damping_rate, p.gamma_inertial,
               p.gamma_drag, p.gamma_friction)
    out: tuple[Array, ...] | None = None
    if all(np.ndim(v) == 1 for v in vectors) and all(np.ndim(v) == 0 for v in scalars) \
            and np.ndim(p.mode) == 0 and np.ndim(p.gamma_scale) == 1:
        out = (*(np.array(v, dtype=np.float64).reshape(1, n) for v in vectors),
               *(np.full(1, float(v)) for v in scalars[:4]), gains(st, p).reshape(1, -1))
    if len(_ONE_ARM) >= 64:
        _ONE_ARM.clear()
    _ONE_ARM[key] = (st, p, out)
    return out


def _columns(st: Structure) -> NDArray[np.int64]:
    return kernels.arg(st.columns, np.int64)


def reference_control(t: ArrayLike, q: ArrayLike, dq: ArrayLike, theta_hat: ArrayLike,
                      model: ArmModel, st: Structure,
                      p: NLinkControllerParams) -> tuple[Array, Array]:
    """tau = Y theta^ - K_D(q) s (+ R) and dtheta^/dt = -Gamma Y^T s (eq. 23, 26, 28),
    K_D(q) = diag(K_D) + lambda H0(q): numpy, the reference that :func:`control` compiles."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    du_r, ddu_r, s = reference(t, q, dq, p)
    y = reference_regressor(q, dq, du_r, ddu_r, model, st)
    lam = np.asarray(p.damping_rate, dtype=np.float64)[..., None]
    damping = np.asarray(p.K_D) * s + lam * np.einsum("...ij,...j->...i",
                                                      nominal_inertia(q, model), s)
    tau = np.einsum("...ij,...j->...i", y, theta_hat) - damping
    mode = np.asarray(p.mode)
    robust = (mode == "adaptive_robust") | (mode == "true_model")
    if np.any(robust):
        b_hat = theta_hat[..., st.n_base:st.n_base + st.n_drag]
        rho = reference_robust_bound(q, dq, b_hat, model, p.fluid_speed_bound)
        norm_s = np.sqrt(np.einsum("...i,...i->...", s, s))
        tau = tau - s * np.where(robust, rho / (norm_s + p.eps), 0.0)[..., None]
    adapt = ((mode == "adaptive_robust") | (mode == "adaptive"))[..., None]  # others hold
    if not np.any(adapt):
        return tau, np.zeros_like(theta_hat)
    return tau, np.where(adapt, -gains(st, p) * np.einsum("...ij,...i->...j", y, s), 0.0)


def step(theta_hat: ArrayLike, t: ArrayLike, q: ArrayLike, dq: ArrayLike, dt: float,
         model: ArmModel, st: Structure, p: NLinkControllerParams,
         previous: tuple[ArrayLike, ArrayLike] | None = None) -> tuple[Array, Array]:
    """(tau_k, theta^_{k+1}): the command at step k and the forward-Euler update of (23),
    then :func:`refine` where the law has a prediction gain or an inertia band: with
    ``previous`` = (dq_{k-1}, tau_{k-1}), the last step's joint speeds and applied torque,
    the composite update's prediction part. Projected on the box [theta_min, theta_max]
    where one is given (Gamma diagonal: the projection does not raise the V of (17))."""
    tau, d_theta = control(t, q, dq, theta_hat, model, st, p)
    theta_next = np.asarray(theta_hat, dtype=np.float64) + dt * d_theta
    if _refines(p):
        return tau, refine(theta_hat, theta_next, q, dq, previous, dt, model, st, p)
    if np.shape(p.theta_min)[-1:] == (0,):
        return tau, theta_next
    return tau, np.clip(theta_next, p.theta_min, p.theta_max)


def _refines(p: NLinkControllerParams) -> bool:
    return bool(np.any(np.asarray(p.prediction_gain) > 0.0)
                or np.any(np.asarray(p.inertia_ratio_min) > 0.0)
                or np.any(np.asarray(p.inertia_ratio_max) < np.inf))


def refine(theta_hat: ArrayLike, theta_next: ArrayLike, q: ArrayLike, dq: ArrayLike,
           previous: tuple[ArrayLike, ArrayLike] | None, dt: float, model: ArmModel,
           st: Structure, p: NLinkControllerParams) -> Array:
    """theta^_{k+1} from (23)'s Euler step theta_next, in the adaptive modes:

    1. the composite update's prediction part (with ``previous``, and kappa > 0):
       theta_next - Gamma W~^T (I / kappa + W~ Gamma W~^T)^-1 e~, with W = Y(q, dq, dq,
       ddq), ddq = (dq - dq_{k-1}) / dt the mean acceleration of the last step under
       its applied tau_{k-1}, e = W theta^ - tau_{k-1} the error of the estimates'
       torque prediction, and W~ = L^-1 W, e~ = L^-1 e with H0(q) = L L^T. This is the
       normalized (projection) form of the gradient on |e~|^2: in the metric Gamma^-1
       it moves theta^ toward the set where W theta^ = tau_{k-1}, by at most all the
       way, whatever kappa (it never overshoots);
    2. the box [theta_min, theta_max] (a clip);
    3. the inertia projection: where an eigenvalue of H0(q)^-1 H^(q) leaves
       [inertia_ratio_min, inertia_ratio_max], the inertial estimates' departure from
       the nominal theta^(0) (whose H is H0) is shrunk by the largest factor that puts
       it back on the band's edge. The band is convex in theta^ and holds the nominal
       and the arm (H0 <= H* within the band); the box alone does not bound H^ as a
       whole.

    Compiled (:func:`uw_arm_sim.model.kernels.refine`): the equations of
    :func:`reference_refine`, one arm at a time.
    """
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    theta_next = np.asarray(theta_next, dtype=np.float64)
    n, n_params = model.dof, len(st.names)
    batch = np.broadcast_shapes(q.shape[:-1], dq.shape[:-1], theta_hat.shape[:-1],
                                theta_next.shape[:-1])
    fixed = _refine_params(model, st, p, batch)
    batch = fixed.batch

    def flat(a: ArrayLike, shape: tuple[int, ...]) -> Array:
        return kernels.arg(np.broadcast_to(np.asarray(a, dtype=np.float64), batch + shape)
                           ).reshape((-1,) + shape)

    dq_prev, tau_prev = (dq, np.zeros(n)) if previous is None else previous
    out = np.empty(batch + (n_params,))
    kernels.refine(flat(q, (n,)), flat(dq, (n,)), flat(dq_prev, (n,)), flat(tau_prev, (n,)),
                   flat(theta_hat, (n_params,)), flat(theta_next, (n_params,)), fixed.gamma,
                   fixed.prediction_gain, float(dt),
                   fixed.has_prev if previous is not None else fixed.no_prev, fixed.lo,
                   fixed.hi, fixed.ratio_min, fixed.ratio_max, _nominal(model, st),
                   _columns(st), st.n_base, int(st.fold.shape[1]), kernels.packed(model),
                   out.reshape(-1, n_params))
    # the modes that hold their estimates hold them (true_model's are the arm's, unboxed)
    return np.where(fixed.adapt, out, theta_next)


@dataclass(frozen=True)
class _RefineParams:
    """What :func:`refine` passes the kernel from the law's parameters, flat per arm."""

    batch: tuple[int, ...]
    adapt: Array  #: batch + (1,): the adaptive modes
    gamma: Array
    prediction_gain: Array
    has_prev: NDArray[np.int64]
    no_prev: NDArray[np.int64]
    lo: Array
    hi: Array
    ratio_min: Array
    ratio_max: Array


_REFINE: dict[tuple[int, int, tuple[int, ...]],
              tuple[Structure, NLinkControllerParams, _RefineParams]] = {}


def _refine_params(model: ArmModel, st: Structure, p: NLinkControllerParams,
                   batch: tuple[int, ...]) -> _RefineParams:
    """The kernel's parameter arrays for ``p`` on a batch of states (prepared once)."""
    key = (id(p), id(st), batch)
    hit = _REFINE.get(key)
    if hit is not None and hit[0] is st and hit[1] is p:
        return hit[2]
    n_params = len(st.names)
    mode = np.asarray(p.mode)
    adapt = (mode == "adaptive_robust") | (mode == "adaptive")
    gamma = gains(st, p)
    box = np.shape(p.theta_min)[-1:] != (0,)
    width = n_params if box else 0
    batch = np.broadcast_shapes(batch, gamma.shape[:-1], mode.shape,
                                np.shape(p.prediction_gain), np.shape(p.inertia_ratio_min),
                                np.shape(p.inertia_ratio_max),
                                np.shape(p.theta_min)[:-1], np.shape(p.theta_max)[:-1])

    def flat(a: ArrayLike, shape: tuple[int, ...], dtype: Any = np.float64) -> Any:
        return kernels.arg(np.broadcast_to(np.asarray(a, dtype=dtype), batch + shape)
                           ).reshape((math.prod(batch),) + shape)  # shape may hold a 0

    out = _RefineParams(
        batch, np.broadcast_to(adapt, batch)[..., None], flat(gamma, (n_params,)),
        flat(np.where(adapt, p.prediction_gain, 0.0), ()), flat(1, (), np.int64),
        flat(0, (), np.int64), flat(p.theta_min if box else np.zeros(0), (width,)),
        flat(p.theta_max if box else np.zeros(0), (width,)),
        flat(np.where(adapt, p.inertia_ratio_min, 0.0), ()),
        flat(np.where(adapt, p.inertia_ratio_max, np.inf), ()))
    if len(_REFINE) >= 64:
        _REFINE.clear()
    _REFINE[key] = (st, p, out)
    return out


def reference_refine(theta_hat: ArrayLike, theta_next: ArrayLike, q: ArrayLike,
                     dq: ArrayLike, previous: tuple[ArrayLike, ArrayLike] | None, dt: float,
                     model: ArmModel, st: Structure, p: NLinkControllerParams) -> Array:
    """:func:`refine` in numpy, for one arm (q (n,)): the reference the kernel compiles."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    out = np.asarray(theta_next, dtype=np.float64).copy()
    if str(p.mode) not in ("adaptive_robust", "adaptive"):
        return out
    h0 = nominal_inertia(q, model)
    low = np.linalg.cholesky(h0)
    gamma = gains(st, p)
    if previous is not None and p.prediction_gain > 0.0:
        ddq = (dq - np.asarray(previous[0], dtype=np.float64)) / dt
        w = reference_regressor(q, dq, dq, ddq, model, st)
        e = np.linalg.solve(low, w @ theta_hat - np.asarray(previous[1], dtype=np.float64))
        w = np.linalg.solve(low, w)
        gram = np.eye(model.dof) / p.prediction_gain + (w * gamma) @ w.T
        out = out - gamma * (w.T @ np.linalg.solve(gram, e))
    box = (p.theta_min, p.theta_max) if len(p.theta_min) else (-np.inf, np.inf)
    out = np.clip(out, *box)
    if p.inertia_ratio_min <= 0.0 and p.inertia_ratio_max == np.inf:
        return out
    nominal = _nominal(model, st)
    inertial = (np.arange(len(out)) < st.n_base) & (st.columns % 25 < 21)
    for _ in range(kernels.INERTIA_PASSES):
        d_h = _inertia_of(np.where(inertial, out - nominal, 0.0), q, model, st)
        a = np.linalg.solve(low, np.linalg.solve(low, d_h).T)
        lam, vec = np.linalg.eigh(0.5 * (a + a.T))
        below, above = p.inertia_ratio_min - 1.0 - lam[0], 1.0 + lam[-1] - p.inertia_ratio_max
        if max(below, above) <= kernels.BAND_TOLERANCE:
            break
        k, target = (0, p.inertia_ratio_min - 1.0) if below >= above else (
            -1, p.inertia_ratio_max - 1.0)
        # u^T dH u = lam_k, linear in theta^: gradient u^T Y(q, 0, 0, u) (H u'')
        u = np.linalg.solve(low.T, vec[:, k])
        zero = np.zeros(model.dof)
        grad = np.where(inertial, u @ reference_regressor(q, zero, zero, u, model, st), 0.0)
        out = np.clip(out + gamma * grad * (target - lam[k]) / np.sum(gamma * grad**2), *box)
    return out


def _inertia_of(theta: Array, q: Array, model: ArmModel, st: Structure) -> Array:
    """H(q) of the inertial estimates theta (the others ignored), (n, n): Y's inertia
    columns are J^T E_p J, so H is the composite inertia of the links' sum_p theta_p E_p."""
    full = np.zeros(st.fold.shape[1])
    full[st.columns[:st.n_base]] = theta[:st.n_base]
    n = model.dof
    body = np.zeros((n, 6, 6))
    for link in range(n):
        for entry, (r, c) in enumerate(linear_params.UPPER):
            body[link, r, c] = body[link, c, r] = full[link * 25 + entry]
    bodies = dataclasses.replace(model, rigid_inertia=body,
                                 added_inertia=np.zeros_like(model.added_inertia))
    return dyn.inertia(q, bodies)


_NOMINAL: dict[int, tuple[Structure, ArmModel, Array]] = {}


def _nominal(model: ArmModel, st: Structure) -> Array:
    """theta^(0): the nominal (dry) estimates, whose H is H0 (computed once per arm)."""
    hit = _NOMINAL.get(id(st))
    if hit is not None and hit[0] is st and hit[1] is model:
        return hit[2]
    out = kernels.arg(linear_params.parameters(np.zeros(model.dof), model, st, dry=True))
    if len(_NOMINAL) >= 64:
        _NOMINAL.clear()
    _NOMINAL[id(st)] = (st, model, out)
    return out


#: The sampled loop's budget: dt times the fastest rate (1/s) that the velocity feedback
#: (K_D(q) s, the reference's H^ K de and the robust term's peak gain rho/eps) gives any
#: mode of H*^-1. The held torque makes a rate r a discrete pole 1 - r dt: unstable past
#: 2, oscillating past 1; 0.5 leaves room for H^ != H* and for rho beyond its estimate.
RATE_BUDGET = 0.5
#: The robust term's share of the budget: its peak gain rho/eps on the lightest mode.
ROBUST_SHARE = 0.1
#: K's share of what the robust term leaves (lambda + K fill it): a small K keeps the
#: reference's H^ K de, which runs on the estimates, from setting a light joint's rate.
K_SHARE = 0.1
#: The adaptation's fastest frequency, as a fraction of the damping's fastest rate.
ADAPT_RATE = 0.25
#: How far the seeded states around qd reach (rad, and peak speeds and accelerations of
#: qd) where each parameter's peak excitation is taken: the loop must stay stable off the
#: trajectory too.
SPREAD = 0.3
#: How far the drag estimates may overshoot the described b when sizing eps.
DRAG_OVERSHOOT = 2.0
#: How far beyond the nominal and the described arm's parameters the box of the estimates
#: reaches, in units of their difference: a half keeps an inertia estimate above half the
#: dry one (the added mass only adds), where H^ K de stays damping.
BOX_REACH = 0.5
#: The composite update's prediction gain kappa, times the adaptation's fastest frequency
#: squared: kappa eig(H0^-1 W Gamma W^T) up to this, so that the normalized step moves
#: the estimates nearly all the way to the last step's torque (1/(1 + 1/100)).
PREDICTION_WEIGHT = 100.0
#: Samples per period of the desired trajectory where H*, rho and Y are evaluated (and
#: as many seeded states around it, SPREAD).
TRAJECTORY_SAMPLES = 32
GAIN_FIELDS = ("K", "K_D", "damping_rate", "gamma_inertial", "gamma_drag", "gamma_friction",
               "gamma_scale", "theta_min", "theta_max", "prediction_gain", "inertia_ratio_min",
               "inertia_ratio_max", "eps")
GROUPS = ("gamma_inertial", "gamma_drag", "gamma_friction")


@dataclass(frozen=True)
class LoopRates:
    """What the gains give the sampled loop along qd (1/s; :func:`loop_rates`)."""

    damping: float  #: fastest eig(H*^-1 K_D(q)): s's fastest decay
    damping_slowest: float  #: slowest eig(H*^-1 K_D(q))
    reference: float  #: fastest eig(H*^-1 H0 K): the reference's H^ K de at the dry start
    robust: float  #: rho_max / (eps min eig H*): the robust term's peak
    budget: float  #: dt (damping + reference + robust), against RATE_BUDGET


def _samples(model: ArmModel, amplitude: tuple[float, ...], omega: float,
             q0: tuple[float, ...]) -> tuple[Array, Array, Array]:
    """qd, dqd, ddqd at TRAJECTORY_SAMPLES points of one period, (S, n) each."""
    n = model.dof
    t = np.arange(TRAJECTORY_SAMPLES) * (2.0 * np.pi / omega / TRAJECTORY_SAMPLES)
    traj = NLinkControllerParams(K=(1.0,) * n, K_D=(1.0,) * n, amplitude=amplitude,
                                 omega=omega, q0=q0)
    return desired_trajectory(t, traj)


def _fastest(h: Array, gain: ArrayLike) -> float:
    """The largest eigenvalue of H^-1 gain over the samples, 1/s."""
    gain = np.broadcast_to(np.asarray(gain, dtype=np.float64), h.shape)
    return float(np.max(np.linalg.eigvals(np.linalg.solve(h, gain)).real))


def _peak_rho(model: ArmModel, qd: Array, dqd: Array, fluid_speed_bound: ArrayLike) -> float:
    """rho along qd with the drag estimates at DRAG_OVERSHOOT times the described b."""
    b = np.array([link.drag for link in model.description.links])
    return float(np.max(robust_bound(qd, dqd, DRAG_OVERSHOOT * np.broadcast_to(b, qd.shape),
                                     model, fluid_speed_bound)))


def _estimate_box(model: ArmModel, st: Structure, q: Array
                  ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(theta_min, theta_max): the nominal and the described arm's parameters (at the
    states q) and BOX_REACH times their largest difference beyond both."""
    nominal = linear_params.parameters(q[0], model, st, dry=True)
    actual = linear_params.parameters(q, model, st)  # (S, p): cos-scaled terms vary
    reach = BOX_REACH * np.max(np.abs(actual - nominal), axis=0)
    lo = np.minimum(nominal, np.min(actual, axis=0)) - reach
    hi = np.maximum(nominal, np.max(actual, axis=0)) + reach
    return tuple(float(v) for v in lo), tuple(float(v) for v in hi)


def loop_rates(model: ArmModel, p: NLinkControllerParams, dt: float) -> LoopRates:
    """The rates the gains of ``p`` give the sampled loop of step dt (s) along its qd."""
    qd, dqd, _ = _samples(model, p.amplitude, p.omega, p.q0 or (0.0,) * model.dof)
    h, h0 = dyn.inertia(qd, model), nominal_inertia(qd, model)
    k_d = np.diag(np.asarray(p.K_D, dtype=np.float64)) + p.damping_rate * h0
    eig = np.linalg.eigvals(np.linalg.solve(h, k_d)).real
    reference = _fastest(h, h0 * np.asarray(p.K, dtype=np.float64))
    robust = _peak_rho(model, qd, dqd, p.fluid_speed_bound) / (
        p.eps * float(np.min(np.linalg.eigvalsh(h))))
    damping = float(np.max(eig))
    return LoopRates(damping, float(np.min(eig)), reference, robust,
                     dt * (damping + reference + robust))


def default_gains(model: ArmModel, st: Structure, dt: float, amplitude: tuple[float, ...],
                  omega: float, q0: tuple[float, ...], fluid_speed_bound: float,
                  given: dict[str, Any] | None = None) -> dict[str, Any]:
    """Gains for the sampled loop of step dt (s) on the desired trajectory (docs/tuning.md).

    H*, H0, rho and Y are taken at TRAJECTORY_SAMPLES points of one period of qd. A gain
    in ``given`` is kept; the others are derived, with r the budget RATE_BUDGET / dt:

    - eps = rho_max / (ROBUST_SHARE r min eig H*): the robust term's peak gain rho/eps
      (28) takes a tenth of the budget on the lightest mode; rho_max is rho along qd
      with b^ = 2 b;
    - lambda + K = (r - robust - fastest eig(H*^-1 diag K_D)) / mu, mu the largest
      eigenvalue of H*^-1 H0 (<= 1): K_D(q) = diag(K_D) + lambda H0(q) and the
      reference's H0 K de share the rest; K = K_SHARE (lambda + K). K_D = 0 and lambda
      so derived, unless K_D is given: then lambda = 0 (the paper's constant K_D);
    - Gamma_jj = gamma_g scale_j: scale_j = 1 / max y_j^T H0^-1 y_j, the parameter's
      peak excitation over qd and seeded states around it (SPREAD), and one gamma_g
      for the derived groups, such that the fastest eig(H0^-1 Y Gamma Y^T) over those
      states is (ADAPT_RATE times the damping's fastest rate)^2. If a group's gain is
      given and gamma_scale is not, gamma_scale is () (the paper's one gain per group);
    - with a derived gamma_scale, the box [theta_min, theta_max] of the estimates: the
      nominal and the described arm's parameters, and BOX_REACH times their
      difference beyond both (:func:`_estimate_box`); otherwise none (()).
    """
    given = dict(given or {})
    n = model.dof
    qd, dqd, ddqd = _samples(model, amplitude, omega, q0)
    h, h0 = dyn.inertia(qd, model), nominal_inertia(qd, model)
    rate = RATE_BUDGET / dt
    h_min = float(np.min(np.linalg.eigvalsh(h)))
    rho = _peak_rho(model, qd, dqd, fluid_speed_bound)
    eps = float(given.get("eps", max(rho / (ROBUST_SHARE * rate * h_min), 1e-6)))
    k_d = np.asarray(given.get("K_D", (0.0,) * n), dtype=np.float64)
    rest = rate - rho / (eps * h_min) - (_fastest(h, np.diag(k_d)) if np.any(k_d) else 0.0)
    if rest <= 0.0 and not ("K" in given and "K_D" in given):
        raise ValueError(f"no stable gains: the robust term's peak rho/eps (eps = {eps:g}) "
                         f"and K_D alone exceed the sampled loop's budget at dt = {dt} s")
    total = rest / _fastest(h, h0)  # lambda + K
    k = np.asarray(given.get("K", (K_SHARE * total,) * n), dtype=np.float64)
    lam = float(given.get("damping_rate", 0.0 if "K_D" in given else total - np.max(k)))
    if lam < 0.0 or (lam == 0.0 and "K_D" not in given):
        raise ValueError(f"no stable gains: K = {k.tolist()} alone exceeds the sampled "
                         f"loop's budget at dt = {dt} s")
    out: dict[str, Any] = {"K": tuple(float(v) for v in k),
                           "K_D": tuple(float(v) for v in k_d), "damping_rate": lam,
                           "eps": eps}
    # the adaptation: peak excitation per parameter over qd and seeded states around it
    rng = np.random.default_rng(0)
    q_s = np.concatenate((qd, qd + SPREAD * rng.normal(size=qd.shape)))
    dq_s = np.concatenate((dqd, dqd + SPREAD * np.max(np.abs(dqd), axis=0)
                           * rng.normal(size=qd.shape)))
    ddq_s = np.concatenate((ddqd, ddqd + SPREAD * np.max(np.abs(ddqd), axis=0)
                            * rng.normal(size=qd.shape)))
    y = regressor(q_s, dq_s, dq_s, ddq_s, model, st)  # (2S, n, p)
    h0_inv_y = np.linalg.solve(nominal_inertia(q_s, model), y)
    peak = np.max(np.einsum("sip,sip->sp", y, h0_inv_y), axis=0)
    live = peak > 1e-20
    composite = False  # the composite update and the inertia band, with a derived Gamma
    if "gamma_scale" in given or any(name in given for name in GROUPS):
        scale = np.asarray(given.get("gamma_scale", ()), dtype=np.float64)
        check_scale(st, scale)
    else:  # a column never excited: its gain is moot, the smallest of the others'
        scale = np.where(live, 1.0 / np.where(live, peak, 1.0),
                         1.0 / max(float(np.max(peak)), 1e-300))
        out["gamma_scale"] = tuple(float(v) for v in scale)
        if "theta_min" not in given and "theta_max" not in given:
            out["theta_min"], out["theta_max"] = _estimate_box(model, st, q_s)
        # the inertia band: H0 <= H* <= mu H0 at the states, and BOX_REACH beyond
        mu = _fastest(nominal_inertia(q_s, model), dyn.inertia(q_s, model))
        out["inertia_ratio_min"] = 1.0 - BOX_REACH
        out["inertia_ratio_max"] = (1.0 + BOX_REACH) * max(mu, 1.0)
        composite = True
    n_fric = len(st.names) - st.n_base - st.n_drag
    group_of = np.repeat(np.arange(3), (st.n_base, st.n_drag, n_fric))
    derived = np.array([name not in given for name in GROUPS])[group_of]
    gamma = derived * (scale if scale.size else 1.0)
    excitation = float(np.max(np.linalg.eigvals(np.einsum(
        "sip,p,sjp->sij", y, gamma, h0_inv_y)).real))
    w_a = ADAPT_RATE * _fastest(h, np.diag(k_d) + lam * h0)
    for name in GROUPS:
        out[name] = w_a**2 / excitation if excitation > 1e-300 else 1.0
    if composite:
        out["prediction_gain"] = PREDICTION_WEIGHT / w_a**2
    out.update({name: value for name, value in given.items() if name in GAIN_FIELDS})
    return out


def parameter_count(desc: ArmDescription) -> int:
    """How many parameters the law estimates for the arm (its Gamma's size)."""
    return len(linear_params.structure(arm_model(desc)).names)


def format_gains(model: ArmModel, st: Structure, p: NLinkControllerParams, dt: float,
                 per_parameter: bool = False) -> str:
    """The gains of ``p`` per joint, the loop budget they use at step dt (s), and Gamma
    (per group; with ``per_parameter`` each parameter's): what the node logs at start
    and ``uwarm gains`` prints."""
    r = loop_rates(model, p, dt)
    qd, _, _ = _samples(model, p.amplitude, p.omega, p.q0 or (0.0,) * model.dof)
    h0_diag = np.diagonal(nominal_inertia(qd, model), axis1=-2, axis2=-1)  # (S, n)
    lam = float(p.damping_rate)
    lines = [f"n-link law gains at dt = {dt * 1e3:g} ms: dt x the loop's fastest rate "
             f"{r.budget:.3f} (budget {RATE_BUDGET}): K_D(q) {r.damping:.1f} 1/s (slowest "
             f"{r.damping_slowest:.1f}), H0 K {r.reference:.1f} 1/s, robust peak rho/eps "
             f"{r.robust:.1f} 1/s",
             f"  K_D(q) = diag(K_D) + lambda H0(q), lambda = {lam:g} 1/s; "
             f"eps = {p.eps:g} rad/s; V_f = {p.fluid_speed_bound:g} m/s; mode {p.mode}",
             f"  {'joint':>5} {'K (1/s)':>10} {'K_D (N m s/rad)':>16} "
             f"{'lambda H0_ii along qd (N m s/rad)':>34}"]
    for i in range(model.dof):
        lo, hi = lam * float(np.min(h0_diag[:, i])), lam * float(np.max(h0_diag[:, i]))
        lines.append(f"  {i + 1:>5} {p.K[i]:>10.4g} {p.K_D[i]:>16.4g} "
                     f"{f'{lo:.4g} .. {hi:.4g}':>34}")
    gamma = gains(st, p)
    for name, lo, hi in (("gamma_inertial", 0, st.n_base),
                         ("gamma_drag", st.n_base, st.n_base + st.n_drag),
                         ("gamma_friction", st.n_base + st.n_drag, len(st.names))):
        part = gamma[lo:hi]
        spread = f"; Gamma_jj {np.min(part):.3g} .. {np.max(part):.3g}" if hi > lo else ""
        lines.append(f"  {name} = {getattr(p, name):.4g} ({hi - lo} parameters{spread})")
    bounded = len(p.theta_min) > 0 and bool(np.any(np.isfinite(p.theta_min)))
    lines.append("  estimates projected on [theta_min, theta_max]" if bounded
                 else "  estimates unbounded (no theta_min, theta_max)")
    lines.append(f"  composite update: prediction_gain = {p.prediction_gain:.4g} s^2"
                 if p.prediction_gain > 0.0 else "  no composite update (prediction_gain 0)")
    lines.append(f"  H^ held in [{p.inertia_ratio_min:.4g}, {p.inertia_ratio_max:.4g}] H0 "
                 f"(eig(H0^-1 H^))" if _refines(dataclasses.replace(p, prediction_gain=0.0))
                 else "  no inertia band")
    if per_parameter:
        box_lo = p.theta_min if bounded else (-np.inf,) * len(st.names)
        box_hi = p.theta_max if bounded else (np.inf,) * len(st.names)
        lines.append(f"  {'parameter':<16} {'Gamma_jj':>12} {'theta_min':>12} {'theta_max':>12}")
        lines += [f"  {name:<16} {g:>12.4g} {a:>12.4g} {b:>12.4g}"
                  for name, g, a, b in zip(st.names, gamma, box_lo, box_hi, strict=True)]
    return "\n".join(lines)


def nlink_controller(values: dict[str, Any], desc: ArmDescription,
                     ocean: OceanParams, dt: float = 0.001) -> NLinkControllerParams:
    """The n-link law's parameters from a controller section; V_f derived if not given,
    and every gain not given derived for the step dt (:func:`default_gains`)."""
    n = desc.dof
    known = {f.name for f in dataclasses.fields(NLinkControllerParams)}
    kwargs: dict[str, Any] = {"amplitude": (0.5,) * n}
    for name, value in values.items():
        if name in known:
            kwargs[name] = tuple(float(v) for v in value) if isinstance(value, list) else value
    if float(kwargs.get("fluid_speed_bound", 0.0)) <= 0.0:
        kwargs["fluid_speed_bound"] = speed_bound(desc, ocean)
    for name in ("damping_rate", "gamma_inertial", "gamma_drag", "gamma_friction", "eps",
                 "omega", "fluid_speed_bound", "prediction_gain", "inertia_ratio_min",
                 "inertia_ratio_max"):
        if name in kwargs:
            kwargs[name] = float(kwargs[name])
    if any(name not in kwargs for name in GAIN_FIELDS):
        model = arm_model(desc)
        kwargs.update(default_gains(
            model, linear_params.structure(model), dt, tuple(kwargs["amplitude"]),
            float(kwargs.get("omega", np.pi)), tuple(kwargs.get("q0", (0.0,) * n)) or
            (0.0,) * n, kwargs["fluid_speed_bound"],
            {name: kwargs[name] for name in GAIN_FIELDS if name in kwargs}))
    out = NLinkControllerParams(**kwargs)
    if len(out.gamma_scale) or len(out.theta_min):
        st = linear_params.structure(arm_model(desc))
        for name in ("gamma_scale", "theta_min"):
            check_scale(st, getattr(out, name), name)
    return out
