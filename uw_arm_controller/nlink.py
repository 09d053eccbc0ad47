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
from uw_arm_sim.model import kernels, linear_params
from uw_arm_sim.model.arm import ArmDescription, ArmModel, cross3
from uw_arm_sim.model.arm_files import arm_model, speed_bound
from uw_arm_sim.model.linear_params import Structure, reference_regressor, regressor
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
        # mode too: an array of modes runs them side by side (one per arm of a batch).
        if not np.all(np.isin(np.asarray(self.mode), MODES)):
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
    """tau = Y theta^ - K_D s (+ R) and dtheta^/dt = -Gamma Y^T s (eq. 23, 26, 28).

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
        sca = [kernels.arg(t).reshape(1), *one[4:7]]
        theta, gamma = kernels.arg(theta_hat).reshape(1, n_params), one[7]
        codes = np.full(1, kernels.MODE_CODES[str(p.mode)], dtype=np.int64)
    else:
        q0 = p.q0 if len(p.q0) else np.zeros(n)
        vectors = (q, dq, p.K, p.K_D, p.amplitude, q0)
        scalars = (t, p.omega, p.eps, p.fluid_speed_bound)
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
    kernels.control(sca[0], vec[0], vec[1], theta, vec[2], vec[3], vec[4], vec[5], sca[1],
                    sca[2], sca[3], gamma, codes, _columns(st),
                    st.n_base, st.n_drag, int(st.fold.shape[1]), kernels.packed(model),
                    tau.reshape(-1, n), d_theta.reshape(-1, n_params))
    return tau, d_theta


_ONE_ARM: dict[int, tuple[Structure, NLinkControllerParams, tuple[Array, ...] | None]] = {}


def _one_arm(st: Structure, p: NLinkControllerParams, n: int) -> tuple[Array, ...] | None:
    """The law's parameters as the kernel takes them for one arm, K, K_D, A, q0 (1, n),
    omega, eps, V_f (1,), Gamma (1, n_params); None if a field holds a batch."""
    key = id(p) ^ (id(st) << 1)
    hit = _ONE_ARM.get(key)
    if hit is not None and hit[0] is st and hit[1] is p:
        return hit[2]
    vectors = (p.K, p.K_D, p.amplitude, p.q0 if len(p.q0) else np.zeros(n))
    scalars = (p.omega, p.eps, p.fluid_speed_bound, p.gamma_inertial, p.gamma_drag,
               p.gamma_friction)
    out: tuple[Array, ...] | None = None
    if all(np.ndim(v) == 1 for v in vectors) and all(np.ndim(v) == 0 for v in scalars) \
            and np.ndim(p.mode) == 0:
        out = (*(np.array(v, dtype=np.float64).reshape(1, n) for v in vectors),
               *(np.full(1, float(v)) for v in scalars[:3]), gains(st, p).reshape(1, -1))
    if len(_ONE_ARM) >= 64:
        _ONE_ARM.clear()
    _ONE_ARM[key] = (st, p, out)
    return out


def _columns(st: Structure) -> NDArray[np.int64]:
    return kernels.arg(st.columns, np.int64)


def reference_control(t: ArrayLike, q: ArrayLike, dq: ArrayLike, theta_hat: ArrayLike,
                      model: ArmModel, st: Structure,
                      p: NLinkControllerParams) -> tuple[Array, Array]:
    """tau = Y theta^ - K_D s (+ R) and dtheta^/dt = -Gamma Y^T s (eq. 23, 26, 28):
    numpy, the reference that :func:`control` compiles."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    theta_hat = np.asarray(theta_hat, dtype=np.float64)
    du_r, ddu_r, s = reference(t, q, dq, p)
    y = reference_regressor(q, dq, du_r, ddu_r, model, st)
    tau = np.einsum("...ij,...j->...i", y, theta_hat) - np.asarray(p.K_D) * s
    mode = np.asarray(p.mode)
    robust = mode == "adaptive_robust"
    if np.any(robust):
        b_hat = theta_hat[..., st.n_base:st.n_base + st.n_drag]
        rho = reference_robust_bound(q, dq, b_hat, model, p.fluid_speed_bound)
        norm_s = np.sqrt(np.einsum("...i,...i->...", s, s))
        tau = tau - s * np.where(robust, rho / (norm_s + p.eps), 0.0)[..., None]
    adapt = (mode != "baseline")[..., None]  # baseline: the estimates held
    if not np.any(adapt):
        return tau, np.zeros_like(theta_hat)
    return tau, np.where(adapt, -gains(st, p) * np.einsum("...ij,...i->...j", y, s), 0.0)


def step(theta_hat: ArrayLike, t: ArrayLike, q: ArrayLike, dq: ArrayLike, dt: float,
         model: ArmModel, st: Structure, p: NLinkControllerParams) -> tuple[Array, Array]:
    """(tau_k, theta^_{k+1}): the command at step k and the forward-Euler update."""
    tau, d_theta = control(t, q, dq, theta_hat, model, st, p)
    return tau, np.asarray(theta_hat, dtype=np.float64) + dt * d_theta


#: The sampled loop's budget: the fastest rate (1/s) that the velocity feedback K_D s, the
#: reference's H^ K de and the robust term's peak gain rho/eps together give any mode of
#: H*^-1, times dt. The held torque makes a rate r a discrete pole 1 - r dt: unstable past
#: 2, oscillating past 1; 0.5 leaves room for H^ != H* and for rho beyond its estimate.
RATE_BUDGET = 0.5
#: The derived loop's rates, 1/s (docs/tuning.md): at most LAMBDA_MAX for K_D s per
#: unit articulated inertia, K for e once s is small (at most a quarter of lambda).
LAMBDA_MAX, K_DEFAULT = 200.0, 10.0
#: The adaptation's natural frequency per group, as a fraction of K: the estimates move
#: slower than the error they learn from.
OMEGA_ADAPT = 0.5
#: Each group's share of OMEGA_ADAPT^2. The drag group's is a tenth: Y_drag b^ cancels
#: the water's damping from the measured motion, so a b^ that overshoots b is negative
#: damping ~ (b^ - b) |v|, which a 6-link arm's adaptation drove to divergence (measured).
ADAPT_SHARE = {"gamma_inertial": 1.0, "gamma_drag": 0.1, "gamma_friction": 1.0}
#: How far the drag estimates may overshoot the described b when sizing eps.
DRAG_OVERSHOOT = 2.0
#: Samples per period of the desired trajectory where H*, rho and Y are evaluated.
TRAJECTORY_SAMPLES = 16
GAIN_FIELDS = ("K", "K_D", "gamma_inertial", "gamma_drag", "gamma_friction", "eps")


def default_gains(model: ArmModel, st: Structure, dt: float, amplitude: tuple[float, ...],
                  omega: float, q0: tuple[float, ...], fluid_speed_bound: float,
                  given: dict[str, Any] | None = None) -> dict[str, Any]:
    """Gains for the sampled loop of step dt (s) on the desired trajectory (docs/tuning.md).

    H*, rho and Y are taken at TRAJECTORY_SAMPLES points of one period of qd. A gain in
    ``given`` is kept; the others are derived:

    - K_D = lambda h: h_i = min 1 / (H*^-1)_ii, the inertia joint i sees with the other
      joints free (the Jacobi scaling of H*^-1, within a factor n of the best diagonal);
    - eps = rho_max / (lambda min_i h_i): the robust term's peak gain rho/eps (28) is no
      faster than K_D on the lightest joint; rho_max is rho along qd with b^ = 2 b;
    - lambda = min(LAMBDA_MAX, (RATE_BUDGET / dt - K) / mu), mu the largest eigenvalue
      of H*^-1 (diag h + min h I): the fastest mode of the sampled loop stays in budget;
    - gamma_g = ADAPT_SHARE_g (OMEGA_ADAPT K)^2 / (3 max eig(H*^-1 Y_g Y_g^T)) per group
      g (inertial, drag, friction): the adaptation (23) against (26) oscillates at most
      at OMEGA_ADAPT K (the drag group at a third of that).
    """
    given = dict(given or {})
    n = model.dof
    t = np.arange(TRAJECTORY_SAMPLES) * (2.0 * np.pi / omega / TRAJECTORY_SAMPLES)
    traj = NLinkControllerParams(K=(1.0,) * n, K_D=(1.0,) * n, amplitude=amplitude,
                                 omega=omega, q0=q0)
    qd, dqd, ddqd = desired_trajectory(t, traj)
    h_all = dyn.inertia(qd, model)  # (S, n, n)
    h_inv = np.linalg.solve(h_all, np.broadcast_to(np.eye(n), h_all.shape))
    h = np.min(1.0 / np.diagonal(h_inv, axis1=-2, axis2=-1), axis=0)  # (n,)
    h_min = float(np.min(h))

    def fastest(gain: Array) -> float:
        """The largest eigenvalue of H*^-1 gain over the samples, 1/s."""
        return float(np.max(np.linalg.eigvals(h_inv @ gain).real))

    k = np.asarray(given.get("K", (K_DEFAULT,) * n), dtype=np.float64)
    mu = fastest(np.diag(h) + h_min * np.eye(n))
    lam = min(LAMBDA_MAX, (RATE_BUDGET / dt - float(np.max(k))) / mu)
    if lam <= 0.0:
        raise ValueError(f"no stable gains: K = {k.tolist()} alone exceeds the sampled "
                         f"loop's budget at dt = {dt} s")
    if "K" not in given:
        k = np.minimum(k, lam / 4.0)
    b = np.array([link.drag for link in model.description.links])
    rho = float(np.max(robust_bound(qd, dqd, DRAG_OVERSHOOT * np.broadcast_to(b, (len(t), n)),
                                    model, fluid_speed_bound)))
    out: dict[str, Any] = {"K": tuple(float(v) for v in k),
                           "K_D": tuple(float(v) for v in lam * h),
                           "eps": max(rho / (lam * h_min), 1e-6)}
    y = regressor(qd, dqd, dqd, ddqd, model, st)  # (S, n, p)
    omega_a = OMEGA_ADAPT * float(np.min(k))
    for name, lo, hi in (("gamma_inertial", 0, st.n_base),
                         ("gamma_drag", st.n_base, st.n_base + st.n_drag),
                         ("gamma_friction", st.n_base + st.n_drag, len(st.names))):
        y_g = y[..., lo:hi]
        excitation = fastest(np.einsum("...ip,...jp->...ij", y_g, y_g)) if hi > lo else 0.0
        # A group that the trajectory does not excite (or that is empty): its gain is moot.
        out[name] = ADAPT_SHARE[name] * omega_a**2 / (3.0 * excitation) \
            if excitation > 1e-12 else 1.0
    out.update({name: value for name, value in given.items() if name in GAIN_FIELDS})
    return out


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
    for name in ("gamma_inertial", "gamma_drag", "gamma_friction", "eps", "omega",
                 "fluid_speed_bound"):
        if name in kwargs:
            kwargs[name] = float(kwargs[name])
    if any(name not in kwargs for name in GAIN_FIELDS):
        model = arm_model(desc)
        kwargs.update(default_gains(
            model, linear_params.structure(model), dt, tuple(kwargs["amplitude"]),
            float(kwargs.get("omega", np.pi)), tuple(kwargs.get("q0", (0.0,) * n)) or
            (0.0,) * n, kwargs["fluid_speed_bound"],
            {name: kwargs[name] for name in GAIN_FIELDS if name in kwargs}))
    return NLinkControllerParams(**kwargs)
