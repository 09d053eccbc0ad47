"""The n-link undersea arm by recursive Newton-Euler (paper eq. 1-13; MODEL.md 8).

Pure numpy, the readable reference of each equation; :func:`step` runs their compiled
restatement (:mod:`uw_arm_sim.model.kernels`, tested equal to :func:`reference_step`).
H*(q) ddq + C*(q, dq) dq + G*(q) + F(dq) + D = tau (13), for any
:class:`uw_arm_sim.model.arm.ArmModel`: H* and C* include the added mass and inertia (5)-(7)
as part of each link's 6x6 inertia, G* is gravity less buoyancy (4), F the joint
friction (8), D the drag from the velocity relative to the water (9)-(12).

Spatial vectors are in the world frame, ordered (angular, linear) with the linear
part at the world origin (Featherstone). Every function broadcasts over leading
batch dimensions: ``q``, ``dq`` are ``(..., n)``, fluid velocities ``(..., P, 3)``
with one row per hydro point (:func:`hydro_points`).

C* is the Christoffel-consistent factorization: per link, with V its velocity,
C u = sum_i J_i^T [M_i dJ_i u + B(M_i, V_i) J_i u] and
B(M, V) w = 1/2 [V x* M w - M (V x w) + w x* M V]. It holds for any symmetric M
(so for added mass), gives C dq = the Newton-Euler bias, dH/dt - 2C skew, and
C(q, x) y = C(q, y) x; a link whose added mass scales with cos q_j adds the
Christoffel terms of that scaling.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model import kernels
from uw_arm_sim.model.arm import ArmModel, cross3, skew

Array = NDArray[np.float64]


def cross_motion(v: Array, m: Array) -> Array:
    """v x m for spatial motion vectors, (..., 6)."""
    w, u = v[..., :3], v[..., 3:]
    return np.concatenate((cross3(w, m[..., :3]),
                           cross3(w, m[..., 3:]) + cross3(u, m[..., :3])), axis=-1)


def cross_force(v: Array, f: Array) -> Array:
    """v x* f for a spatial motion vector v and force vector f, (..., 6)."""
    w, u = v[..., :3], v[..., 3:]
    return np.concatenate((cross3(w, f[..., :3]) + cross3(u, f[..., 3:]),
                           cross3(w, f[..., 3:])), axis=-1)


def _matvec(m: Array, v: Array) -> Array:
    return np.einsum("...ij,...j->...i", m, v)


def _rcumsum(x: Array, axis: int) -> Array:
    """Sums over links i >= k (the backward pass), along ``axis``."""
    return np.flip(np.cumsum(np.flip(x, axis=axis), axis=axis), axis=axis)


@dataclass(frozen=True)
class Frames:
    """The arm at q: link frames, joint screws and world-frame inertias (n links)."""

    rotation: Array  #: segment frame axes (x along the link) in the world, (..., n, 3, 3)
    origin: Array  #: link frame origins (on the joint axes), m, (..., n, 3)
    screw: Array  #: joint screws S_i = (a_i, p_i x a_i), (..., n, 6)
    inertia: Array  #: M_i = M_RB + scale M_A, world frame, (..., n, 6, 6)
    added: Array  #: M_A unscaled, world frame, (..., n, 6, 6)
    scale: Array  #: the added mass's scale cos q_j (1 for none), (..., n)
    dscale: Array  #: its gradient d scale / dq, (..., n, n)


def _axis_rotation(axis: Array, angle: Array) -> Array:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``, (..., 3, 3)."""
    k = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def motion_to_body(rotation: Array, origin: Array) -> Array:
    """X^-1: world motion vectors into a frame's axes at its origin, (..., 6, 6)."""
    x_inv = np.zeros(rotation.shape[:-2] + (6, 6))
    rt = np.swapaxes(rotation, -1, -2)
    x_inv[..., :3, :3] = rt
    x_inv[..., 3:, 3:] = rt
    x_inv[..., 3:, :3] = -rt @ skew(origin)
    return x_inv


def _to_world(m_body: Array, rotation: Array, origin: Array) -> Array:
    """X^-T M X^-1: a 6x6 inertia from link axes at the link origin to the world frame."""
    x_inv = motion_to_body(rotation, origin)
    return np.swapaxes(x_inv, -1, -2) @ m_body @ x_inv


def frames(q: ArrayLike, model: ArmModel) -> Frames:
    """Forward kinematics and the world-frame inertias at q (the forward pass)."""
    q = np.asarray(q, dtype=np.float64)
    batch = q.shape[:-1]
    rot_prev = np.broadcast_to(model.base_rotation, batch + (3, 3))
    org_prev = np.broadcast_to(model.base, batch + (3,))
    rotations, origins = [], []
    for i in range(model.dof):
        joint = rot_prev @ model.joint_rotation[i]
        origins.append(org_prev + _matvec(rot_prev, model.joint_origin[i]))
        rotations.append(joint @ _axis_rotation(model.axis[i], q[..., i]))
        rot_prev, org_prev = rotations[-1], origins[-1]
    rotation, origin = np.stack(rotations, axis=-3), np.stack(origins, axis=-2)
    a = _matvec(rotation, model.axis)
    screw = np.concatenate((a, cross3(origin, a)), axis=-1)
    rigid = _to_world(model.rigid_inertia, rotation, origin)
    added = _to_world(model.added_inertia, rotation, origin)
    scale = np.ones(batch + (model.dof,))
    dscale = np.zeros(batch + (model.dof, model.dof))
    for i, j in enumerate(model.scale_joint):
        if j >= 0:
            scale[..., i] = np.cos(q[..., j])
            dscale[..., i, j] = -np.sin(q[..., j])
    inertia = rigid + scale[..., None, None] * added
    return Frames(rotation, origin, screw, inertia, added, scale, dscale)


def link_velocities(fr: Frames, dq: ArrayLike) -> Array:
    """V_i = sum_{j <= i} S_j dq_j, the links' spatial velocities, (..., n, 6)."""
    return np.cumsum(fr.screw * np.asarray(dq, dtype=np.float64)[..., None], axis=-2)


def project(fr: Frames, f: Array) -> Array:
    """tau_k = S_k . sum_{i >= k} f_i: link forces (..., n, 6) to joint torques (..., n)."""
    return np.einsum("...ka,...ka->...k", fr.screw, _rcumsum(f, axis=-2))


def inertia(q: ArrayLike, model: ArmModel) -> Array:
    """H*(q) by composite inertias: H_kl = S_k^T (sum_{i >= max(k,l)} M_i) S_l, (..., n, n)."""
    fr = frames(q, model)
    return _inertia(fr)


def indefinite_inertia(model: ArmModel, samples: int = 256,
                       seed: int = 0) -> tuple[Array, float] | None:
    """A q (rad) where H*(q) is not positive definite, with its smallest eigenvalue
    over its largest; None if H* is positive definite at every q tried.

    Tried: q = 0, each cos-scaled joint at pi (where the added mass it scales counts
    against the rigid mass) and ``samples`` seeded draws in [-pi, pi]^n. A sample, not
    a proof: it catches added mass that outweighs a link and joints that move nothing.
    """
    n = model.dof
    q = [np.zeros(n)]
    for j in sorted({int(j) for j in model.scale_joint if j >= 0}):
        q.append(np.zeros(n))
        q[-1][j] = np.pi
    q_all = np.concatenate((np.stack(q), np.random.default_rng(seed).uniform(
        -np.pi, np.pi, (samples, n))))
    eig = np.linalg.eigvalsh(inertia(q_all, model))
    ratio = eig[:, 0] / np.maximum(eig[:, -1], 1e-300)
    worst = int(np.argmin(ratio))
    return (q_all[worst], float(ratio[worst])) if ratio[worst] <= 1e-12 else None


def _inertia(fr: Frames) -> Array:
    composite = _rcumsum(fr.inertia, axis=-3)
    n = fr.screw.shape[-2]
    idx = np.maximum.outer(np.arange(n), np.arange(n))
    mc = composite[..., idx, :, :]  # (..., n, n, 6, 6)
    return np.einsum("...ka,...klab,...lb->...kl", fr.screw, mc, fr.screw)


def _b_product(m: Array, v: Array, w: Array) -> Array:
    """B(M, V) w = 1/2 [V x* M w - M (V x w) + w x* M V] (the module docstring)."""
    return 0.5 * (cross_force(v, _matvec(m, w)) - _matvec(m, cross_motion(v, w))
                  + cross_force(w, _matvec(m, v)))


def coriolis_product(fr: Frames, dq: ArrayLike, u: ArrayLike) -> Array:
    """C*(q, dq) u, N m, (..., n): the Christoffel-consistent C* applied to u."""
    dq, u = np.asarray(dq, dtype=np.float64), np.asarray(u, dtype=np.float64)
    v = link_velocities(fr, dq)
    w = np.cumsum(fr.screw * u[..., None], axis=-2)
    dj_u = np.cumsum(cross_motion(v, fr.screw) * u[..., None], axis=-2)
    out = project(fr, _matvec(fr.inertia, dj_u) + _b_product(fr.inertia, v, w))
    if np.any(fr.dscale):
        # a link with M = M_RB + f(q) M_A: C += 1/2 [f' J^T M_A J + a grad f^T - grad f a^T],
        # a = J^T M_A J dq (the Christoffel symbols of the scaling)
        for i in range(fr.screw.shape[-2]):
            grad = fr.dscale[..., i, :]
            if not np.any(grad):
                continue  # no scaling, or sin q_j = 0 everywhere: no extra terms
            mask = np.zeros(fr.screw.shape[-2])
            mask[: i + 1] = 1.0
            a_w = fr.added[..., i, :, :]
            j_t = fr.screw * mask[:, None]  # J_i^T as rows S_k, k <= i
            a = np.einsum("...ka,...a->...k", j_t, _matvec(a_w, v[..., i, :]))
            jaju = np.einsum("...ka,...a->...k", j_t, _matvec(a_w, w[..., i, :]))
            f_dot = np.einsum("...k,...k->...", grad, dq)[..., None]
            out = out + 0.5 * (f_dot * jaju
                               + a * np.einsum("...k,...k->...", grad, u)[..., None]
                               - grad * np.einsum("...k,...k->...", a, u)[..., None])
    return out


def coriolis(q: ArrayLike, dq: ArrayLike, model: ArmModel) -> Array:
    """C*(q, dq) as a matrix, columns C* e_j, (..., n, n)."""
    fr = frames(q, model)
    dq = np.asarray(dq, dtype=np.float64)
    cols = [coriolis_product(fr, dq, np.broadcast_to(e, dq.shape)) for e in np.eye(model.dof)]
    return np.stack(cols, axis=-1)


def gravity(q: ArrayLike, model: ArmModel) -> Array:
    """G*(q): gravity less buoyancy (eq. 4) with the sign of the left-hand side, (..., n)."""
    return _gravity(frames(q, model), model)


def _net_first_moments(fr: Frames, model: ArmModel) -> Array:
    """h_i = (m_i - rho V_i) p0_i + R_i (m_i c_i - rho V_i b_i): net first moment, world."""
    return (model.weight[:, 0, None] * fr.origin
            + _matvec(fr.rotation, model.weight[:, 1:]))


def _gravity(fr: Frames, model: ArmModel) -> Array:
    h = _net_first_moments(fr, model)
    g = model.gravity
    wrench = np.concatenate((cross3(h, g), model.weight[:, 0, None] * g
                             * np.ones_like(h)), axis=-1)
    return -project(fr, wrench)


def potential_energy(q: ArrayLike, model: ArmModel) -> Array:
    """U = -g . sum_i h_i, J, (...): gravity less buoyancy; G* = dU/dq."""
    return -np.einsum("...ia,a->...", _net_first_moments(frames(q, model), model),
                      model.gravity)


def friction(dq: ArrayLike, model: ArmModel) -> Array:
    """F = c tanh(dq / dq_c) + v dq (eq. 8, sgn smoothed over dq_c), N m, (..., n)."""
    dq = np.asarray(dq, dtype=np.float64)
    return model.coulomb * np.tanh(dq / model.coulomb_velocity) + model.viscous * dq


# -- the water ---------------------------------------------------------------------------


@dataclass(frozen=True)
class HydroPoints:
    """The points where the water acts, with what the drag and its bound need (P points)."""

    position: Array  #: world, m, (..., P, 3)
    velocity: Array  #: of the arm there, m/s, (..., P, 3)
    link_axis: Array  #: the unit axis of the point's link (its segment), (..., P, 3)
    weight: Array  #: b at the point, N s^2/m^2, scaled by |cos q_j| where declared, (..., P)


def _points(fr: Frames, model: ArmModel) -> Array:
    """World positions of the hydro points, (..., P, 3)."""
    out = []
    for i, pts in enumerate(model.drag_points):
        out.append(fr.origin[..., i, None, :] + np.einsum("...ab,pb->...pa",
                                                          fr.rotation[..., i, :, :], pts))
    return np.concatenate(out, axis=-2)


def hydro_points(q: ArrayLike, model: ArmModel) -> Array:
    """Where the plant needs the water's velocity: one point per link (lumped model) or
    the Gauss points of each link (strip model), world, m, (..., P, 3).

    Compiled (:func:`uw_arm_sim.model.kernels.hydro_points`): the equations of
    :func:`reference_hydro_points`, one state at a time."""
    q = np.asarray(q, dtype=np.float64)
    out = np.empty(q.shape[:-1] + (model.n_points, 3))
    kernels.hydro_points(kernels.arg(q).reshape(-1, model.dof), kernels.packed(model),
                         out.reshape(-1, model.n_points, 3))
    return out


def reference_hydro_points(q: ArrayLike, model: ArmModel) -> Array:
    """:func:`hydro_points` in numpy: the reference that it compiles."""
    return _points(frames(q, model), model)


def hydro(fr: Frames, dq: Array, model: ArmModel, per_unit_b: bool = False) -> HydroPoints:
    """The hydro points at (q, dq); with ``per_unit_b`` each weight is the point's share of
    its link's b (1 lumped, w/L strip): the drag per unit coefficient (the regressor's)."""
    x = _points(fr, model)
    link = model.link_of_point
    v = link_velocities(fr, dq)[..., link, :]
    velocity = v[..., 3:] + cross3(v[..., :3], x)
    axis = fr.rotation[..., 0][..., link, :]  # the segment frame's x: along the link
    if per_unit_b:
        weight = model.drag_unit
    elif np.any(model.scale_joint >= 0):
        weight = np.concatenate(model.drag_weights) * np.abs(fr.scale[..., link])
    else:
        weight = np.concatenate(model.drag_weights)
    return HydroPoints(x, velocity, axis, np.broadcast_to(weight, x.shape[:-1]))


def cross_flow(v: Array, axis: Array) -> Array:
    """The part of v normal to the link axis, (..., 3)."""
    return v - np.einsum("...a,...a->...", v, axis)[..., None] * axis


def point_forces_to_torques(fr: Frames, model: ArmModel, x: Array, force: Array) -> Array:
    """Generalized forces of point forces ``force`` at world points ``x``, (..., n)."""
    n = model.dof
    wrench = np.concatenate((cross3(x, force), force), axis=-1)
    per_link = np.zeros(wrench.shape[:-2] + (n, 6))
    for i in range(n):
        per_link[..., i, :] = wrench[..., model.link_of_point == i, :].sum(axis=-2)
    return project(fr, per_link)


def _drag(fr: Frames, dq: Array, u_fluid: ArrayLike, model: ArmModel) -> Array:
    hp = hydro(fr, dq, model)
    w = cross_flow(hp.velocity - np.asarray(u_fluid, dtype=np.float64), hp.link_axis)
    speed = np.sqrt(np.einsum("...a,...a->...", w, w))
    # D has the sign of the left-hand side: it is minus the drag's generalized force.
    return point_forces_to_torques(fr, model, hp.position,
                                   (hp.weight * speed)[..., None] * w)


def drag(q: ArrayLike, dq: ArrayLike, u_fluid: ArrayLike, model: ArmModel) -> Array:
    """D = sum_p J_p^T b_p w_p |w_p|, w_p the cross-flow of the relative velocity (10)-(12)."""
    return _drag(frames(q, model), np.asarray(dq, dtype=np.float64), u_fluid, model)


def joint_acceleration(q: ArrayLike, dq: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike,
                       model: ArmModel) -> Array:
    """ddq solving H* ddq = tau - C* dq - G* - F - D (eq. 13), rad/s^2, (..., n)."""
    fr = frames(q, model)
    dq = np.asarray(dq, dtype=np.float64)
    rhs = (np.asarray(tau, dtype=np.float64) - coriolis_product(fr, dq, dq)
           - _gravity(fr, model) - friction(dq, model) - _drag(fr, dq, u_fluid, model))
    return cast(Array, np.linalg.solve(_inertia(fr), rhs[..., None])[..., 0])


@dataclass(frozen=True)
class TrueArms:
    """The true arms of a batch of states that share one geometry (:func:`true_arms`):
    each its own added mass and inertia (5) and drag coefficients (11)."""

    model: ArmModel  #: the first arm: the geometry, the rigid bodies, buoyancy, friction
    added_inertia: Array  #: M_A of each arm, link axes, (B, n, 6, 6)
    drag_weight: Array  #: b at each hydro point of each arm, (B, P)


def same_geometry(a: ArmModel, b: ArmModel) -> bool:
    """Whether two arms differ at most in their added mass and inertia and drag b."""
    pa, pb = kernels.packed(a), kernels.packed(b)
    return all(np.array_equal(cast(Array, x), cast(Array, y))
               for name, x, y in zip(pa._fields, pa, pb, strict=True)
               if name not in ("added_inertia", "drag_weight"))


def true_arms(models: Sequence[ArmModel]) -> TrueArms:
    """The :class:`TrueArms` of models that share a geometry (ValueError if not)."""
    first = models[0]
    for other in models[1:]:
        if other is not first and not same_geometry(first, other):
            raise ValueError("true arms of one batch may differ only in added mass and drag")
    return TrueArms(first, np.stack([kernels.packed(m).added_inertia for m in models]),
                    np.stack([kernels.packed(m).drag_weight for m in models]))


def step(x: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, dt: float,
         model: ArmModel, arms: TrueArms | None = None) -> Array:
    """One classical RK4 step of length dt (s); tau and u_fluid held over it, (..., 2n).

    With ``arms``, x is (B, 2n) and state b steps the true arm b of ``arms`` (model
    gives the geometry). Compiled (:func:`uw_arm_sim.model.kernels.rk4`): the equations
    of :func:`reference_step`, one state at a time.
    """
    x = np.asarray(x, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)
    u_fluid = np.asarray(u_fluid, dtype=np.float64)
    n, p = model.dof, model.n_points
    pk = kernels.packed(model)
    if arms is None:
        added, drag_weight = pk.added_inertia[None], pk.drag_weight[None]
    else:
        if x.shape != (len(arms.added_inertia), 2 * n):
            raise ValueError(f"step: x must be (B, 2n) = {(len(arms.added_inertia), 2 * n)} "
                             f"for B true arms, got {x.shape}")
        added, drag_weight = arms.added_inertia, arms.drag_weight
    if x.shape == (2 * n,) and tau.shape == (n,) and u_fluid.shape == (p, 3):  # one arm
        out = np.empty(2 * n)
        kernels.rk4(kernels.arg(x).reshape(1, 2 * n), kernels.arg(tau).reshape(1, n),
                    kernels.arg(u_fluid).reshape(1, p, 3), float(dt), pk, added, drag_weight,
                    out.reshape(1, 2 * n))
        return out
    batch = np.broadcast_shapes(x.shape[:-1], tau.shape[:-1], u_fluid.shape[:-2])

    def flat(a: Array, shape: tuple[int, ...]) -> Array:
        return kernels.arg(np.broadcast_to(a, batch + shape)).reshape((-1,) + shape)

    out = np.empty(batch + (2 * n,))
    kernels.rk4(flat(x, (2 * n,)), flat(tau, (n,)), flat(u_fluid, (p, 3)), float(dt), pk,
                added, drag_weight, out.reshape(-1, 2 * n))
    return out


def reference_step(x: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, dt: float,
                   model: ArmModel) -> Array:
    """One classical RK4 step of length dt (s); tau and u_fluid held over it, (..., 2n):
    numpy, the reference that :func:`step` compiles."""
    x = np.asarray(x, dtype=np.float64)
    n = model.dof

    def derivative(x: Array) -> Array:
        q, dq = x[..., :n], x[..., n:]
        return np.concatenate((dq, joint_acceleration(q, dq, tau, u_fluid, model)), axis=-1)

    k1 = derivative(x)
    k2 = derivative(x + 0.5 * dt * k1)
    k3 = derivative(x + 0.5 * dt * k2)
    k4 = derivative(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def kinetic_energy(q: ArrayLike, dq: ArrayLike, model: ArmModel) -> Array:
    """T = 1/2 dq^T H*(q) dq, J, (...)."""
    dq = np.asarray(dq, dtype=np.float64)
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, inertia(q, model), dq)


def end_effector(q: ArrayLike, model: ArmModel) -> Array:
    """World position of the last link's tip, m, (..., 3)."""
    fr = frames(q, model)
    return fr.origin[..., -1, :] + _matvec(fr.rotation[..., -1, :, :], model.tip)


def centroids(q: ArrayLike, model: ArmModel) -> Array:
    """World positions of the link centroids, m, (..., n, 3)."""
    fr = frames(q, model)
    return fr.origin + _matvec(fr.rotation, model.centroid)
