"""The n-link core for one arm at a time, compiled: the same equations as
:mod:`uw_arm_sim.model.dynamics` and :mod:`uw_arm_sim.model.linear_params`, in loops.

numba (``@njit(cache=True)``; MODEL.md 8). The numpy modules are the readable reference
of each equation, cited there by number; these kernels restate them on scalars, for
a batch of B states of one arm, each state in a loop of its own. The numpy code pays
~1 us of dispatch per array operation on 6-vectors, about a hundred of them per
derivative; a kernel pays one dispatch per call. test/test_kernels.py holds the two
equal (1e-12).

Each kernel takes the model as a :class:`Packed` tuple of arrays (:func:`packed`),
built once per :class:`ArmModel`. Spatial vectors are (angular, linear) in the world
frame at its origin, as in ``dynamics``.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from uw_arm_sim.model.arm import ArmModel
from uw_arm_sim.model.jit import arg, jit

Array = NDArray[np.float64]

#: the upper triangle of a symmetric 6x6 matrix, as linear_params.UPPER
_UPPER = np.array([(r, c) for r in range(6) for c in range(r, 6)], dtype=np.int64)


class Packed(NamedTuple):
    """An :class:`ArmModel`'s arrays as the kernels take them (n links, P points)."""

    joint_rotation: Array  #: (n, 3, 3)
    joint_origin: Array  #: (n, 3)
    axis: Array  #: (n, 3)
    base_rotation: Array  #: (3, 3)
    base: Array  #: (3,)
    rigid_inertia: Array  #: (n, 6, 6)
    added_inertia: Array  #: (n, 6, 6)
    scale_joint: NDArray[np.int64]  #: (n,)
    weight: Array  #: (n, 4)
    gravity: Array  #: (3,)
    points: Array  #: drag points in their link's axes, (P, 3)
    link_of_point: NDArray[np.int64]  #: (P,)
    drag_weight: Array  #: b at each point, (P,)
    drag_unit: Array  #: each point's share of its link's b, (P,)
    coulomb: Array  #: (n,)
    viscous: Array  #: (n,)
    coulomb_velocity: float
    friction_joints: NDArray[np.int64]  #: joints whose friction the regressor carries


_CACHE: OrderedDict[int, tuple[ArmModel, Packed]] = OrderedDict()


def packed(model: ArmModel) -> Packed:
    """The kernels' arrays of ``model``, built once (the last 64 models are kept)."""
    hit = _CACHE.get(id(model))
    if hit is not None and hit[0] is model:
        _CACHE.move_to_end(id(model))
        return hit[1]
    fric = np.flatnonzero((model.coulomb > 0.0) | (model.viscous > 0.0)).astype(np.int64)
    out = Packed(
        joint_rotation=arg(model.joint_rotation), joint_origin=arg(model.joint_origin),
        axis=arg(model.axis), base_rotation=arg(model.base_rotation), base=arg(model.base),
        rigid_inertia=arg(model.rigid_inertia), added_inertia=arg(model.added_inertia),
        scale_joint=arg(model.scale_joint, np.int64), weight=arg(model.weight),
        gravity=arg(model.gravity), points=arg(np.concatenate(model.drag_points)),
        link_of_point=arg(model.link_of_point, np.int64),
        drag_weight=arg(np.concatenate(model.drag_weights)), drag_unit=arg(model.drag_unit),
        coulomb=arg(model.coulomb), viscous=arg(model.viscous),
        coulomb_velocity=float(model.coulomb_velocity), friction_joints=fric)
    _CACHE[id(model)] = (model, out)
    while len(_CACHE) > 64:
        _CACHE.popitem(last=False)
    return out


# -- small vector algebra --------------------------------------------------------------


@jit
def _cross(a: Any, b: Any, out: Any) -> None:
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    out[0], out[1], out[2] = x, y, z


@jit
def _cross_motion(v: Any, m: Any, out: Any) -> None:
    """v x m for spatial motion vectors (dynamics.cross_motion)."""
    w0, w1, w2, u0, u1, u2 = v[0], v[1], v[2], v[3], v[4], v[5]
    m0, m1, m2, m3, m4, m5 = m[0], m[1], m[2], m[3], m[4], m[5]
    out[0] = w1 * m2 - w2 * m1
    out[1] = w2 * m0 - w0 * m2
    out[2] = w0 * m1 - w1 * m0
    out[3] = (w1 * m5 - w2 * m4) + (u1 * m2 - u2 * m1)
    out[4] = (w2 * m3 - w0 * m5) + (u2 * m0 - u0 * m2)
    out[5] = (w0 * m4 - w1 * m3) + (u0 * m1 - u1 * m0)


@jit
def _cross_force(v: Any, f: Any, out: Any) -> None:
    """v x* f for a motion vector v and a force vector f (dynamics.cross_force)."""
    w0, w1, w2, u0, u1, u2 = v[0], v[1], v[2], v[3], v[4], v[5]
    f0, f1, f2, f3, f4, f5 = f[0], f[1], f[2], f[3], f[4], f[5]
    out[0] = (w1 * f2 - w2 * f1) + (u1 * f5 - u2 * f4)
    out[1] = (w2 * f0 - w0 * f2) + (u2 * f3 - u0 * f5)
    out[2] = (w0 * f1 - w1 * f0) + (u0 * f4 - u1 * f3)
    out[3] = w1 * f5 - w2 * f4
    out[4] = w2 * f3 - w0 * f5
    out[5] = w0 * f4 - w1 * f3


@jit
def _matvec6(m: Any, v: Any, out: Any) -> None:
    for r in range(6):
        acc = 0.0
        for c in range(6):
            acc += m[r, c] * v[c]
        out[r] = acc


@jit
def _dot(a: Any, b: Any) -> float:
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


# -- the forward pass: frames, screws, world inertias (dynamics.frames) ------------------


@jit
def _motion_to_body(rot: Any, org: Any, x_inv: Any) -> None:
    """X^-1 = [[R^T, 0], [-R^T [o]x, R^T]] (dynamics.motion_to_body)."""
    for r in range(6):
        for c in range(6):
            x_inv[r, c] = 0.0
    for r in range(3):
        for c in range(3):
            x_inv[r, c] = rot[c, r]
            x_inv[3 + r, 3 + c] = rot[c, r]
    # -R^T [o]x: row r is -(a x o), a = R[:, r] (a^T [o]x = a x o)
    o0, o1, o2 = org[0], org[1], org[2]
    for r in range(3):
        a0, a1, a2 = rot[0, r], rot[1, r], rot[2, r]
        x_inv[3 + r, 0] = -(a1 * o2 - a2 * o1)
        x_inv[3 + r, 1] = -(a2 * o0 - a0 * o2)
        x_inv[3 + r, 2] = -(a0 * o1 - a1 * o0)


@jit
def _frames(q: Any, pk: Any, added_inertia: Any, rot: Any, org: Any, screw: Any,
            inertia: Any, added: Any, scale: Any, dscale: Any) -> None:
    """The forward pass at q; ``added_inertia`` (n, 6, 6) the true arm's M_A (pk's, or
    one arm's of a batch of true arms that share pk's geometry)."""
    (joint_rotation, joint_origin, axis, base_rotation, base, rigid_inertia) = pk[:6]
    scale_joint = pk[7]
    n = q.shape[0]
    rot_prev = base_rotation.copy()
    org_prev = base.copy()
    joint = np.empty((3, 3))
    rodrigues = np.empty((3, 3))
    x_inv = np.empty((6, 6))
    tmp = np.empty((6, 6))
    for i in range(n):
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot_prev[r, c] * joint_origin[i, c]
            org[i, r] = org_prev[r] + acc
            for c in range(3):
                acc = 0.0
                for m in range(3):
                    acc += rot_prev[r, m] * joint_rotation[i, m, c]
                joint[r, c] = acc
        # Rodrigues: I + s K + (1 - c) K K
        k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
        s, cq = np.sin(q[i]), np.cos(q[i])
        kk = np.array([[0.0, -k2, k1], [k2, 0.0, -k0], [-k1, k0, 0.0]])
        for r in range(3):
            for c in range(3):
                k2rc = 0.0
                for m in range(3):
                    k2rc += kk[r, m] * kk[m, c]
                rodrigues[r, c] = (1.0 if r == c else 0.0) + s * kk[r, c] + (1.0 - cq) * k2rc
        for r in range(3):
            for c in range(3):
                acc = 0.0
                for m in range(3):
                    acc += joint[r, m] * rodrigues[m, c]
                rot[i, r, c] = acc
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot[i, r, c] * axis[i, c]
            screw[i, r] = acc
        _cross(org[i], screw[i, :3], screw[i, 3:])
        # world inertias X^-T M X^-1
        _motion_to_body(rot[i], org[i], x_inv)
        for which in range(2):
            body = rigid_inertia[i] if which == 0 else added_inertia[i]
            out = inertia[i] if which == 0 else added[i]
            for r in range(6):
                for c in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += body[r, m] * x_inv[m, c]
                    tmp[r, c] = acc
            for r in range(6):
                for c in range(6):
                    acc = 0.0
                    for m in range(6):
                        acc += x_inv[m, r] * tmp[m, c]
                    out[r, c] = acc
        rot_prev = rot[i]
        org_prev = org[i]
    for i in range(n):
        for j in range(n):
            dscale[i, j] = 0.0
        scale[i] = 1.0
        j = scale_joint[i]
        if j >= 0:
            scale[i] = np.cos(q[j])
            dscale[i, j] = -np.sin(q[j])
        for r in range(6):
            for c in range(6):
                inertia[i, r, c] += scale[i] * added[i, r, c]


# -- eq. 13: H*, C* dq, G*, F, D and ddq ---------------------------------------------------


@jit
def _project(screw: Any, f: Any, out: Any) -> None:
    """tau_k = S_k . sum_{i >= k} f_i (dynamics.project)."""
    n = screw.shape[0]
    acc = np.zeros(6)
    for k in range(n - 1, -1, -1):
        for a in range(6):
            acc[a] += f[k, a]
        out[k] = _dot(screw[k], acc)


@jit
def _joint_acceleration(q: Any, dq: Any, tau: Any, u_fluid: Any, pk: Any, added_inertia: Any,
                        drag_weight: Any, ddq: Any) -> None:
    """ddq solving H* ddq = tau - C* dq - G* - F - D (eq. 13; dynamics.joint_acceleration),
    with the true arm's M_A (n, 6, 6) and drag b at each point (P,)."""
    scale_joint, weight, gravity = pk[7], pk[8], pk[9]
    points, link_of_point = pk[10], pk[11]
    coulomb, viscous, coulomb_velocity = pk[14], pk[15], pk[16]
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    _frames(q, pk, added_inertia, rot, org, screw, inertia, added, scale, dscale)
    h = np.empty((n, n))
    _composite_inertia(screw, inertia, h)
    ms = np.empty(6)
    # C* dq (dynamics.coriolis_product with u = dq)
    v = np.empty((n, 6))
    dj = np.empty((n, 6))
    acc_v = np.zeros(6)
    acc_dj = np.zeros(6)
    cm = np.empty(6)
    for i in range(n):
        for a in range(6):
            acc_v[a] += screw[i, a] * dq[i]
            v[i, a] = acc_v[a]
        _cross_motion(v[i], screw[i], cm)
        for a in range(6):
            acc_dj[a] += cm[a] * dq[i]
            dj[i, a] = acc_dj[a]
    f = np.empty((n, 6))
    mw = np.empty(6)
    mv = np.empty(6)
    t1 = np.empty(6)
    t2 = np.empty(6)
    t3 = np.empty(6)
    for i in range(n):
        _matvec6(inertia[i], dj[i], ms)
        # B(M, V) w = 1/2 [V x* M w - M (V x w) + w x* M V], w = V here
        _matvec6(inertia[i], v[i], mw)
        _cross_force(v[i], mw, t1)
        _cross_motion(v[i], v[i], cm)
        _matvec6(inertia[i], cm, t2)
        mv[:] = mw
        _cross_force(v[i], mv, t3)
        for a in range(6):
            f[i, a] = ms[a] + 0.5 * (t1[a] - t2[a] + t3[a])
    c_dq = np.empty(n)
    _project(screw, f, c_dq)
    # the Christoffel terms of a cos-scaled added mass
    aw = np.empty(6)
    for i in range(n):
        j = scale_joint[i]
        if j < 0:
            continue
        grad_j = dscale[i, j]
        _matvec6(added[i], v[i], aw)
        a_dot_u = 0.0
        a_k = np.zeros(n)
        for k in range(i + 1):
            a_k[k] = _dot(screw[k], aw)
            a_dot_u += a_k[k] * dq[k]
        f_dot = grad_j * dq[j]
        grad_u = grad_j * dq[j]
        for k in range(n):
            jaju = a_k[k]  # w_i = v_i: J^T M_A J u = a
            gk = grad_j if k == j else 0.0
            c_dq[k] = c_dq[k] + 0.5 * (f_dot * jaju + a_k[k] * grad_u - gk * a_dot_u)
    # G*: gravity less buoyancy (eq. 4)
    wrench = np.empty((n, 6))
    hv = np.empty(3)
    for i in range(n):
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot[i, r, c] * weight[i, 1 + c]
            hv[r] = weight[i, 0] * org[i, r] + acc
        _cross(hv, gravity, wrench[i, :3])
        for r in range(3):
            wrench[i, 3 + r] = weight[i, 0] * gravity[r]
    g_star = np.empty(n)
    _project(screw, wrench, g_star)
    # D: drag on the cross-flow of the relative velocity (eq. 9-12)
    for i in range(n):
        for a in range(6):
            wrench[i, a] = 0.0
    x = np.empty(3)
    vel = np.empty(3)
    force = np.empty(3)
    mom = np.empty(3)
    for p in range(points.shape[0]):
        li = link_of_point[p]
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot[li, r, c] * points[p, c]
            x[r] = org[li, r] + acc
        _cross(v[li, :3], x, vel)
        for r in range(3):
            vel[r] = v[li, 3 + r] + vel[r] - u_fluid[p, r]
        ax0, ax1, ax2 = rot[li, 0, 0], rot[li, 1, 0], rot[li, 2, 0]
        along = vel[0] * ax0 + vel[1] * ax1 + vel[2] * ax2
        vel[0] -= along * ax0
        vel[1] -= along * ax1
        vel[2] -= along * ax2
        speed = np.sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        wgt = drag_weight[p] * abs(scale[li])
        for r in range(3):
            force[r] = (wgt * speed) * vel[r]
        _cross(x, force, mom)
        for r in range(3):
            wrench[li, r] += mom[r]
            wrench[li, 3 + r] += force[r]
    d = np.empty(n)
    _project(screw, wrench, d)
    rhs = np.empty(n)
    for k in range(n):
        fric = coulomb[k] * np.tanh(dq[k] / coulomb_velocity) + viscous[k] * dq[k]
        rhs[k] = tau[k] - c_dq[k] + g_star[k] - fric - d[k]
    _solve(h, rhs, ddq)


@jit
def _composite_inertia(screw: Any, inertia: Any, h: Any) -> None:
    """H by composite inertias (dynamics._inertia): screws (n, 6), world inertias
    (n, 6, 6), out (n, n)."""
    n = screw.shape[0]
    comp = np.zeros((6, 6))
    ms = np.empty(6)
    for k in range(n - 1, -1, -1):
        for r in range(6):
            for c in range(6):
                comp[r, c] += inertia[k, r, c]
        _matvec6(comp, screw[k], ms)
        for m in range(k + 1):  # H_km = S_m . Mc_k S_k for m <= k
            h[k, m] = _dot(screw[m], ms)
            h[m, k] = h[k, m]


@jit
def _solve(h: Any, rhs: Any, out: Any) -> None:
    """x solving H x = rhs by Gaussian elimination with partial pivoting (LAPACK's dgesv
    in loops; numba's np.linalg.solve refuses a NaN, where numpy's returns NaN). H and
    rhs are overwritten."""
    n = rhs.shape[0]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(h[r, c]) > abs(h[p, c]):
                p = r
        if p != c:
            for k in range(n):
                h[c, k], h[p, k] = h[p, k], h[c, k]
            rhs[c], rhs[p] = rhs[p], rhs[c]
        for r in range(c + 1, n):
            f = h[r, c] / h[c, c]
            for k in range(c, n):
                h[r, k] -= f * h[c, k]
            rhs[r] -= f * rhs[c]
    for c in range(n - 1, -1, -1):
        acc = rhs[c]
        for k in range(c + 1, n):
            acc -= h[c, k] * out[k]
        out[c] = acc / h[c, c]


@jit
def rk4(x: Any, tau: Any, u_fluid: Any, dt: float, pk: Any, added_inertia: Any,
        drag_weight: Any, out: Any) -> None:
    """One classical RK4 step of each of B states (dynamics.step): x, out (B, 2n),
    tau (B, n), u_fluid (B, P, 3); the true arms' M_A (A, n, 6, 6) and drag b (A, P),
    A = 1 (pk's) or B (one true arm per state, pk's geometry)."""
    n = x.shape[1] // 2
    per_state = added_inertia.shape[0] > 1
    k = np.empty((4, 2 * n))
    xs = np.empty(2 * n)
    ddq = np.empty(n)
    for b in range(x.shape[0]):
        for stage in range(4):
            if stage == 0:
                xs[:] = x[b]
            else:
                h = dt if stage == 3 else 0.5 * dt
                for i in range(2 * n):
                    xs[i] = x[b, i] + h * k[stage - 1, i]
            a = b if per_state else 0
            _joint_acceleration(xs[:n], xs[n:], tau[b], u_fluid[b], pk, added_inertia[a],
                                drag_weight[a], ddq)
            k[stage, :n] = xs[n:]
            k[stage, n:] = ddq
        for i in range(2 * n):
            out[b, i] = x[b, i] + (dt / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i]
                                                 + k[3, i])


@jit
def hydro_points(q: Any, pk: Any, out: Any) -> None:
    """World positions of the hydro points of each of B states (dynamics.hydro_points):
    q (B, n), out (B, P, 3)."""
    points, link_of_point = pk[10], pk[11]
    n = q.shape[1]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    for b in range(q.shape[0]):
        _frames(q[b], pk, pk[6], rot, org, screw, inertia, added, scale, dscale)
        for p in range(points.shape[0]):
            li = link_of_point[p]
            for r in range(3):
                acc = 0.0
                for c in range(3):
                    acc += rot[li, r, c] * points[p, c]
                out[b, p, r] = org[li, r] + acc


# -- eq. 22: the regressor (linear_params.full_regressor) -------------------------------


@jit
def _basis_times(p: int, x: Any, out: Any) -> None:
    """E_p x for the symmetric basis matrix E_p of the upper-triangle entry p."""
    for a in range(6):
        out[a] = 0.0
    r, c = _UPPER[p, 0], _UPPER[p, 1]
    out[r] = x[c]
    out[c] = x[r]


@jit
def full_regressor(q: Any, dq: Any, du_r: Any, ddu_r: Any, pk: Any, out: Any) -> None:
    """Y_full of each of B states (linear_params.full_regressor): q, dq, du_r, ddu_r (B, n),
    out (B, n, n_full)."""
    for b in range(q.shape[0]):
        _regressor_one(q[b], dq[b], du_r[b], ddu_r[b], pk, out[b])


@jit
def _regressor_one(q: Any, dq: Any, du_r: Any, ddu_r: Any, pk: Any, out: Any) -> None:
    """Y_full at one state, (n, n_full)."""
    gravity, link_of_point, drag_unit = pk[9], pk[11], pk[13]
    points, coulomb_velocity, friction_joints = pk[10], pk[16], pk[17]
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    v = np.empty((n, 6))
    w = np.empty((n, 6))
    a = np.empty((n, 6))
    x_inv = np.empty((6, 6))
    vb = np.empty(6)
    wb = np.empty(6)
    ab = np.empty(6)
    sb = np.empty((n, 6))
    cm = np.empty(6)
    vxw = np.empty(6)
    e_a = np.empty(6)
    e_w = np.empty(6)
    e_v = np.empty(6)
    t1 = np.empty(6)
    t3 = np.empty(6)
    e_vxw = np.empty(6)
    f_in = np.empty(6)
    wrench = np.empty(6)
    x = np.empty(3)
    vel = np.empty(3)
    force = np.empty(3)
    out[:, :] = 0.0
    _frames(q, pk, pk[6], rot, org, screw, inertia, added, scale, dscale)
    acc_v = np.zeros(6)
    acc_w = np.zeros(6)
    acc_a = np.zeros(6)
    for i in range(n):
        for c in range(6):
            acc_v[c] += screw[i, c] * dq[i]
            v[i, c] = acc_v[c]
        _cross_motion(v[i], screw[i], cm)
        for c in range(6):
            acc_w[c] += screw[i, c] * du_r[i]
            w[i, c] = acc_w[c]
            acc_a[c] += screw[i, c] * ddu_r[i] + cm[c] * du_r[i]
            a[i, c] = acc_a[c]
    for i in range(n):
        _motion_to_body(rot[i], org[i], x_inv)
        _matvec6(x_inv, v[i], vb)
        _matvec6(x_inv, w[i], wb)
        _matvec6(x_inv, a[i], ab)
        for k in range(i + 1):
            _matvec6(x_inv, screw[k], sb[k])
        _cross_motion(vb, wb, vxw)
        for p in range(21):
            # f = E a + 1/2 [v x* (E w) - E (v x w) + w x* (E v)]
            _basis_times(p, ab, e_a)
            _basis_times(p, wb, e_w)
            _basis_times(p, vb, e_v)
            _basis_times(p, vxw, e_vxw)
            _cross_force(vb, e_w, t1)
            _cross_force(wb, e_v, t3)
            for c in range(6):
                f_in[c] = e_a[c] + 0.5 * (t1[c] - e_vxw[c] + t3[c])
            for k in range(i + 1):
                out[k, i * 25 + p] = _dot(sb[k], f_in)
        # weight: G = -J^T wrench, per unit net weight and per unit net first moment
        _cross(org[i], gravity, wrench[:3])
        wrench[3:] = gravity
        for k in range(i + 1):
            out[k, i * 25 + 21] = -_dot(screw[k], wrench)
        for c in range(3):
            x[0], x[1], x[2] = rot[i, 0, c], rot[i, 1, c], rot[i, 2, c]
            _cross(x, gravity, wrench[:3])
            wrench[3:] = 0.0
            for k in range(i + 1):
                out[k, i * 25 + 22 + c] = -_dot(screw[k], wrench)
    # drag from the measured motion, per unit b of each link
    for p in range(points.shape[0]):
        li = link_of_point[p]
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot[li, r, c] * points[p, c]
            x[r] = org[li, r] + acc
        _cross(v[li, :3], x, vel)
        for r in range(3):
            vel[r] = v[li, 3 + r] + vel[r]
        ax0, ax1, ax2 = rot[li, 0, 0], rot[li, 1, 0], rot[li, 2, 0]
        along = vel[0] * ax0 + vel[1] * ax1 + vel[2] * ax2
        vel[0] -= along * ax0
        vel[1] -= along * ax1
        vel[2] -= along * ax2
        speed = np.sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        for r in range(3):
            force[r] = (drag_unit[p] * speed) * vel[r]
        _cross(x, force, wrench[:3])
        wrench[3:] = force
        for k in range(li + 1):
            out[k, 25 * n + li] += _dot(screw[k], wrench)
    for m in range(friction_joints.shape[0]):
        j = friction_joints[m]
        out[j, 26 * n + 2 * m] = np.tanh(dq[j] / coulomb_velocity)
        out[j, 26 * n + 2 * m + 1] = dq[j]


# -- eq. 25, 28: the robust bound (uw_arm_controller.nlink.robust_bound) ----------------


@jit
def robust_bound(q: Any, dq: Any, b_hat: Any, fluid_speed_bound: Any, pk: Any,
                 out: Any) -> None:
    """rho of each of B states: q, dq (B, n), b_hat (B, n), fluid_speed_bound (B,), out (B,)."""
    for b in range(q.shape[0]):
        out[b] = _rho_one(q[b], dq[b], b_hat[b], fluid_speed_bound[b], pk)


@jit
def _rho_one(q: Any, dq: Any, b_hat: Any, v_f: float, pk: Any) -> float:
    """rho at one state."""
    points, link_of_point, drag_unit = pk[10], pk[11], pk[13]
    n = q.shape[0]
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    v = np.empty((n, 6))
    x = np.empty(3)
    vel = np.empty(3)
    d = np.empty(3)
    lever = np.empty(3)
    per_joint = np.empty(n)
    _frames(q, pk, pk[6], rot, org, screw, inertia, added, scale, dscale)
    acc_v = np.zeros(6)
    for i in range(n):
        for c in range(6):
            acc_v[c] += screw[i, c] * dq[i]
            v[i, c] = acc_v[c]
    per_joint[:] = 0.0
    for p in range(points.shape[0]):
        li = link_of_point[p]
        for r in range(3):
            acc = 0.0
            for c in range(3):
                acc += rot[li, r, c] * points[p, c]
            x[r] = org[li, r] + acc
        _cross(v[li, :3], x, vel)
        for r in range(3):
            vel[r] = v[li, 3 + r] + vel[r]
        ax0, ax1, ax2 = rot[li, 0, 0], rot[li, 1, 0], rot[li, 2, 0]
        along = vel[0] * ax0 + vel[1] * ax1 + vel[2] * ax2
        vel[0] -= along * ax0
        vel[1] -= along * ax1
        vel[2] -= along * ax2
        speed = np.sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        g = max(b_hat[li], 0.0) * drag_unit[p] * (2.0 * speed * v_f + v_f * v_f)
        for k in range(li + 1):
            for r in range(3):
                d[r] = x[r] - org[k, r]
            _cross(screw[k, :3], d, lever)
            along = lever[0] * ax0 + lever[1] * ax1 + lever[2] * ax2
            lever[0] -= along * ax0
            lever[1] -= along * ax1
            lever[2] -= along * ax2
            per_joint[k] += np.sqrt(lever[0] * lever[0] + lever[1] * lever[1]
                                    + lever[2] * lever[2]) * g
    return np.sqrt(_dot(per_joint, per_joint))


# -- eq. 14, 23, 26, 28: the n-link law (uw_arm_controller.nlink.control) ----------------

#: the law's modes, as uw_arm_controller.nlink.MODES
MODE_CODES = {"adaptive_robust": 0, "adaptive": 1, "baseline": 2, "true_model": 3}


@jit
def control(t: Any, q: Any, dq: Any, theta_hat: Any, k_gain: Any, k_d: Any, damping_rate: Any,
            amplitude: Any, q0: Any, omega: Any, eps: Any, fluid_speed_bound: Any, gamma: Any,
            mode: Any, columns: Any, n_base: int, n_drag: int, n_full: int, pk: Any, tau: Any,
            d_theta: Any) -> None:
    """tau = Y theta^ - K_D(q) s (+ R) and dtheta^/dt = -Gamma Y^T s of each of B arms
    (nlink.control), K_D(q) = diag(K_D) + lambda H0(q): t, omega, eps, fluid_speed_bound,
    lambda, mode (B,: MODE_CODES); q, dq, K, K_D, A, q0, tau (B, n); theta_hat, gamma
    (Gamma's diagonal), d_theta (B, n_params)."""
    n = q.shape[1]
    n_params = columns.shape[0]
    y_full = np.empty((n, n_full))
    du_r = np.empty(n)
    ddu_r = np.empty(n)
    s = np.empty(n)
    b_hat = np.empty(n_drag)
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    no_added = np.zeros((n, 6, 6))
    h0 = np.empty((n, n))
    for b in range(q.shape[0]):
        # the desired trajectory qd = q0 + A (1 - cos(omega t)) and the reference (14)
        w = omega[b]
        cw, sw = np.cos(w * t[b]), np.sin(w * t[b])
        for i in range(n):
            amp = amplitude[b, i]
            qd = q0[b, i] + amp * (1.0 - cw)
            dqd = amp * w * sw
            ddqd = amp * w * w * cw
            du_r[i] = dqd - k_gain[b, i] * (q[b, i] - qd)
            ddu_r[i] = ddqd - k_gain[b, i] * (dq[b, i] - dqd)
            s[i] = dq[b, i] - du_r[i]
        _regressor_one(q[b], dq[b], du_r, ddu_r, pk, y_full)
        lam = damping_rate[b]
        if lam != 0.0:  # H0: the rigid bodies alone
            _frames(q[b], pk, no_added, rot, org, screw, inertia, added, scale, dscale)
            _composite_inertia(screw, inertia, h0)
        for i in range(n):
            acc = 0.0
            for m in range(n_params):
                acc += y_full[i, columns[m]] * theta_hat[b, m]
            damping = k_d[b, i] * s[i]
            if lam != 0.0:
                h0s = 0.0
                for j in range(n):
                    h0s += h0[i, j] * s[j]
                damping = damping + lam * h0s
            tau[b, i] = acc - damping
        if mode[b] == 0 or mode[b] == 3:
            for m in range(n_drag):
                b_hat[m] = theta_hat[b, n_base + m]
            rho = _rho_one(q[b], dq[b], b_hat, fluid_speed_bound[b], pk)
            gain = rho / (np.sqrt(_dot(s, s)) + eps[b])
            for i in range(n):
                tau[b, i] = tau[b, i] - s[i] * gain
        for m in range(n_params):
            if mode[b] >= 2:  # baseline, true_model: the estimates held
                d_theta[b, m] = 0.0
                continue
            acc = 0.0
            for i in range(n):
                acc += y_full[i, columns[m]] * s[i]
            d_theta[b, m] = -gamma[b, m] * acc


# -- the composite update and the inertia projection (uw_arm_controller.nlink.refine) --


@jit
def _cholesky(a: Any, low: Any) -> bool:
    """low, lower-triangular, with low low^T = a (n, n); False if a is not positive
    definite (a NaN included)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            low[i, j] = 0.0
    for i in range(n):
        for j in range(i + 1):
            acc = a[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            if i == j:
                if not acc > 0.0:
                    return False
                low[i, i] = np.sqrt(acc)
            else:
                low[i, j] = acc / low[j, j]
    return True


@jit
def _lower_solve_rows(low: Any, a: Any) -> None:
    """a <- low^-1 a, in place, for a (n, m)."""
    n = a.shape[0]
    for i in range(n):
        for c in range(a.shape[1]):
            acc = a[i, c]
            for k in range(i):
                acc -= low[i, k] * a[k, c]
            a[i, c] = acc / low[i, i]


@jit
def refine(q: Any, dq: Any, dq_prev: Any, tau_prev: Any, theta: Any, theta_next: Any,
           gamma: Any, prediction_gain: Any, dt: float, has_prev: Any, lo: Any, hi: Any,
           ratio_min: Any, ratio_max: Any, theta0: Any, columns: Any, n_base: int,
           n_full: int, pk: Any, out: Any) -> None:
    """theta^_{k+1} of each of B arms from the gradient step theta_next (nlink.refine):
    the composite update's prediction part, the box, the inertia projection. q, dq,
    dq_prev, tau_prev (B, n); theta, theta_next, gamma, out (B, n_params);
    prediction_gain, has_prev, ratio_min, ratio_max (B,); lo, hi (B, n_params) or (B, 0);
    theta0 the nominal estimates (n_params,)."""
    n = q.shape[1]
    n_params = columns.shape[0]
    y_full = np.empty((n, n_full))
    w = np.empty((n, n_params))
    e = np.empty(n)
    z = np.empty(n)
    ddq = np.empty(n)
    gram = np.empty((n, n))
    rot = np.empty((n, 3, 3))
    org = np.empty((n, 3))
    screw = np.empty((n, 6))
    inertia = np.empty((n, 6, 6))
    added = np.empty((n, 6, 6))
    scale = np.empty(n)
    dscale = np.empty((n, n))
    no_added = np.zeros((n, 6, 6))
    h0 = np.empty((n, n))
    low = np.empty((n, n))
    body = np.empty((n, 6, 6))
    world = np.empty((n, 6, 6))
    x_inv = np.empty((6, 6))
    tmp = np.empty((6, 6))
    d_h = np.empty((n, n))
    for b in range(q.shape[0]):
        for m in range(n_params):
            out[b, m] = theta_next[b, m]
        bounded = ratio_min[b] > 0.0 or ratio_max[b] < np.inf
        predict = has_prev[b] != 0 and prediction_gain[b] > 0.0
        if predict or bounded:  # H0 = L L^T at q
            _frames(q[b], pk, no_added, rot, org, screw, inertia, added, scale, dscale)
            _composite_inertia(screw, inertia, h0)
            if not _cholesky(h0, low):
                continue
        if predict:
            _composite_step(q[b], dq[b], dq_prev[b], tau_prev[b], theta[b], gamma[b],
                            prediction_gain[b], dt, columns, pk, low, ddq, y_full, w,
                            e, z, gram, out[b])
        _clip(out[b], lo[b], hi[b])
        if not bounded:
            continue
        for _ in range(INERTIA_PASSES):  # alternating projections: band, box
            if not _inertia_projection(out[b], gamma[b], ratio_min[b], ratio_max[b], theta0,
                                       columns, n_base, q[b], rot, org, screw, low, body,
                                       world, x_inv, tmp, d_h):
                break
            _clip(out[b], lo[b], hi[b])


@jit
def _composite_step(q: Any, dq: Any, dq_prev: Any, tau_prev: Any, theta: Any, gamma: Any,
                    kappa: float, dt: float, columns: Any, pk: Any, low: Any,
                    ddq: Any, y_full: Any, w: Any, e: Any, z: Any, gram: Any,
                    out: Any) -> None:
    """refine's prediction part for one arm, in place on out: W = Y(q, dq, dq, ddq),
    e = W theta^ - tau_{k-1}, both through L^-1 (H0 = L L^T at q), and the normalized
    step out -= Gamma W~^T (I / kappa + W~ Gamma W~^T)^-1 e~."""
    n, n_params = q.shape[0], columns.shape[0]
    for i in range(n):
        ddq[i] = (dq[i] - dq_prev[i]) / dt
    _regressor_one(q, dq, dq, ddq, pk, y_full)
    for i in range(n):
        acc = 0.0
        for m in range(n_params):
            w[i, m] = y_full[i, columns[m]]
            acc += w[i, m] * theta[m]
        e[i] = acc - tau_prev[i]
    _lower_solve_rows(low, w)
    for i in range(n):
        acc = e[i]
        for k in range(i):
            acc -= low[i, k] * e[k]
        e[i] = acc / low[i, i]
    for i in range(n):  # I / kappa + W~ Gamma W~^T
        for j in range(n):
            acc = 0.0
            for m in range(n_params):
                acc += w[i, m] * gamma[m] * w[j, m]
            gram[i, j] = acc + (1.0 / kappa if i == j else 0.0)
    _solve(gram, e, z)
    for m in range(n_params):
        acc = 0.0
        for i in range(n):
            acc += w[i, m] * z[i]
        out[m] -= gamma[m] * acc


#: passes of the inertia projection and the box per step (each pass puts the most
#: violated eigenvalue on the band's edge)
INERTIA_PASSES = 3
#: how far past the band's edge an eigenvalue of H0^-1 H^ is taken as on it (rounding)
BAND_TOLERANCE = 1e-12


@jit
def _clip(theta: Any, lo: Any, hi: Any) -> None:
    """theta on the box [lo, hi] (none if lo is empty), in place."""
    if lo.shape[0] == 0:
        return
    for m in range(theta.shape[0]):
        theta[m] = min(max(theta[m], lo[m]), hi[m])


@jit
def _inertia_change(theta: Any, theta0: Any, columns: Any, n_base: int, rot: Any, org: Any,
                    screw: Any, body: Any, world: Any, x_inv: Any, tmp: Any,
                    d_h: Any) -> None:
    """d_h = H(theta^ - theta0) at the frames' q, from the inertial base parameters."""
    n = rot.shape[0]
    for i in range(n):
        for r in range(6):
            for c in range(6):
                body[i, r, c] = 0.0
    for m in range(n_base):
        col = columns[m]
        link, entry = col // 25, col % 25
        if entry < 21:
            r, c = _UPPER[entry, 0], _UPPER[entry, 1]
            body[link, r, c] = theta[m] - theta0[m]
            body[link, c, r] = theta[m] - theta0[m]
    for i in range(n):  # X^-T dM X^-1, as _frames
        _motion_to_body(rot[i], org[i], x_inv)
        for r in range(6):
            for c in range(6):
                acc = 0.0
                for k in range(6):
                    acc += body[i, r, k] * x_inv[k, c]
                tmp[r, c] = acc
        for r in range(6):
            for c in range(6):
                acc = 0.0
                for k in range(6):
                    acc += x_inv[k, r] * tmp[k, c]
                world[i, r, c] = acc
    _composite_inertia(screw, world, d_h)


@jit
def _band_gradient(u: Any, gamma: Any, columns: Any, n_base: int, rot: Any, org: Any,
                   screw: Any, x_inv: Any, grad: Any) -> float:
    """grad = d(u^T H(theta^) u) / d theta^ on the inertial base parameters (the rest 0);
    its norm in the metric Gamma."""
    n = rot.shape[0]
    motion = np.zeros(6)
    per_u = np.empty((n, 6))
    for i in range(n):
        for c in range(6):
            motion[c] += screw[i, c] * u[i]
        _motion_to_body(rot[i], org[i], x_inv)
        _matvec6(x_inv, motion, per_u[i])
    norm = 0.0
    for m in range(n_base):
        col = columns[m]
        link, entry = col // 25, col % 25
        if entry < 21:
            r, c = _UPPER[entry, 0], _UPPER[entry, 1]
            grad[m] = per_u[link, r] * per_u[link, c] * (1.0 if r == c else 2.0)
            norm += gamma[m] * grad[m] * grad[m]
    return norm


@jit
def _inertia_projection(theta: Any, gamma: Any, ratio_min: float, ratio_max: float,
                        theta0: Any, columns: Any, n_base: int, q: Any, rot: Any, org: Any,
                        screw: Any, low: Any, body: Any, world: Any, x_inv: Any, tmp: Any,
                        d_h: Any) -> bool:
    """One pass of nlink.refine's inertia projection at q, in place; False if every
    eigenvalue of H0^-1 H^ is in [ratio_min, ratio_max] (nothing done). The frames and
    L (H0 = L L^T) are q's."""
    n = q.shape[0]
    _inertia_change(theta, theta0, columns, n_base, rot, org, screw, body, world, x_inv,
                    tmp, d_h)
    # A = L^-1 dH L^-T: H0^-1 H^ has the eigenvalues 1 + eig(A)
    _lower_solve_rows(low, d_h)
    a = d_h.T.copy()
    _lower_solve_rows(low, a)
    for i in range(n):
        for j in range(n):
            if not np.isfinite(a[i, j]):
                return False
    lam, vec = np.linalg.eigh(0.5 * (a + a.T))
    below, above = ratio_min - 1.0 - lam[0], 1.0 + lam[n - 1] - ratio_max
    if max(below, above) <= BAND_TOLERANCE:
        return False
    k, target = (0, ratio_min - 1.0) if below >= above else (n - 1, ratio_max - 1.0)
    # u = L^-T v: u^T dH u = v^T A v = lam_k, linear in theta^: with a_i = X_i^-1 J_i u
    # link i's motion per u in its axes, u^T H u = sum_i a_i^T M_i a_i, so the gradient
    # on entry (r, c) of M_i is a_ir a_ic, twice off the diagonal
    u = vec[:, k].copy()
    for i in range(n - 1, -1, -1):
        acc = u[i]
        for j in range(i + 1, n):
            acc -= low[j, i] * u[j]
        u[i] = acc / low[i, i]
    grad = np.zeros(n_base)
    norm = _band_gradient(u, gamma, columns, n_base, rot, org, screw, x_inv, grad)
    if not norm > 0.0:
        return False
    # the projection in the metric Gamma^-1 on the half-space u^T H^ u - u^T H0 u >= or
    # <= target, which holds the band
    step = (target - lam[k]) / norm
    for m in range(n_base):
        theta[m] += gamma[m] * grad[m] * step
    return True


def warm_up() -> float:
    """Compile (or load from numba's cache) every kernel as the wrappers call them, on a
    one-link arm; seconds taken (warm_up.every_kernel: paper_kernels' too)."""
    import time

    from uw_arm_sim.model.arm import ArmDescription, Link, model_from_description

    start = time.perf_counter()
    model = model_from_description(ArmDescription(links=(Link(drag=1.0, viscous=0.1),)))
    pk = packed(model)
    one, two = np.zeros((1, 1)), np.zeros((1, 2))
    rk4(two, one, np.zeros((1, 1, 3)), 1e-3, pk, pk.added_inertia[None], pk.drag_weight[None],
        np.empty((1, 2)))
    n_full = 26 + 2
    full_regressor(one, one, one, one, pk, np.empty((1, 1, n_full)))
    robust_bound(one, one, one, np.zeros(1), pk, np.empty(1))
    hydro_points(one, pk, np.empty((1, 1, 3)))
    columns = np.arange(n_full, dtype=np.int64)
    control(np.zeros(1), one, one, np.zeros((1, n_full)), one, one, np.ones(1), one, one,
            np.ones(1), np.ones(1), np.zeros(1), np.ones((1, n_full)), np.zeros(1, dtype=np.int64),
            columns, 0, 1, n_full, pk,
            np.empty((1, 1)), np.empty((1, n_full)))
    vec, prm = np.zeros((1, 1)), np.zeros((1, n_full))
    refine(vec, vec, vec, vec, prm, prm, np.ones((1, n_full)), np.ones(1), 1e-3,
           np.ones(1, dtype=np.int64), np.zeros((1, 0)), np.zeros((1, 0)), np.full(1, 0.5),
           np.full(1, 2.0), np.zeros(n_full), columns, 0, n_full, pk, np.empty((1, n_full)))
    return time.perf_counter() - start
