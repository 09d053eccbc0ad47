"""The two-link undersea arm of the paper case (MODEL.md sections 1, 2, 4; eq. 32, 33).

Pure numpy. State ``x = (q1, q2, dq1, dq2)`` in rad and rad/s. Every function
broadcasts over leading batch dimensions: ``q`` and ``dq`` are ``(..., 2)``,
``x`` is ``(..., 4)``, fluid velocities are ``(..., 2, 3)`` (one row per link).
The model is H*(q) ddq + C*(q, dq) dq + D = tau, with no gravity term since the
joint axes are vertical.

Parameters batch too: a float field of :class:`ArmParams` may hold an array of
shape ``(...)``, one value per arm, and ``base`` one of shape ``(..., 3)``; the
state then carries the same batch (``uw_arm_sim.experiment.scenario.stack_params``).

Each equation is written once, on components: a "part" is a float or an array
of the batch shape, a small matrix a tuple of rows of parts, ``None`` for an
entry that is zero by construction. Components keep a single arm to cheap
scalar arithmetic and a large batch to whole-array operations; the public
functions pack them into arrays.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model.text import plain

Array = NDArray[np.float64]
#: A parameter: one float, or an array of one value per arm of a batch.
FloatField = float | Array
#: One component of a batched quantity: a float or an array of the batch shape.
Part = Any
#: A small matrix of parts; None marks an entry that is zero by construction.
Matrix = Sequence[Sequence[Part | None]]


@dataclass(frozen=True)
class ArmParams:
    """Table 1, the base and the true added mass, inertia and drag (section 5)."""

    m1: FloatField = 8.0  #: kg
    m2: FloatField = 5.0  #: kg
    I1: FloatField = 0.172  #: kg m^2, about the centroid
    I2: FloatField = 0.067  #: kg m^2
    r1: FloatField = 0.05  #: m
    r2: FloatField = 0.03  #: m
    L1: FloatField = 0.5  #: m
    L2: FloatField = 0.4  #: m
    Lc1: FloatField = 0.25  #: m
    Lc2: FloatField = 0.2  #: m
    base: tuple[float, float, float] | Array = (0.0, 0.0, -5.0)  #: m, on the seabed
    m_ad1: FloatField = 2.0  #: added mass of link 1, kg
    m_ad2: FloatField = 1.5  #: added mass of link 2 is m_ad2 cos q2, kg
    I_ad1: FloatField = 0.1  #: added inertia of link 1, kg m^2
    I_ad2: FloatField = 0.04  #: added inertia of link 2 is I_ad2 cos q2, kg m^2
    b1: FloatField = 1.17  #: drag coefficient of link 1, N s^2/m^2
    b2: FloatField = 0.34  #: drag coefficient of link 2 is b2 |cos q2|, N s^2/m^2
    #: False holds m_ad2, I_ad2, b2 constant (as if cos q2 = 1): the model the
    #: controller's regressor matches exactly.
    configuration_dependent: bool = True

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "L1", "L2"):
            if not np.all(np.asarray(getattr(self, name), dtype=np.float64) > 0.0):
                raise ValueError(f"{name} must be positive, got {plain(getattr(self, name))}")
        for name in ("I1", "I2", "r1", "r2", "Lc1", "Lc2", "b1", "b2", "m_ad1", "I_ad1"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if not np.all(np.isfinite(value) & (value >= 0.0)):
                raise ValueError(f"{name} must be finite and >= 0, got {plain(value)}")
        base = np.asarray(self.base, dtype=np.float64)
        if base.shape[-1:] != (3,) or not np.all(np.isfinite(base)):
            raise ValueError(f"base must be 3 finite numbers, got {plain(self.base)}")
        if np.any(np.asarray(self.m2) - np.abs(self.m_ad2) <= 0.0) or np.any(
                np.asarray(self.I2) - np.abs(self.I_ad2) < 0.0):
            raise ValueError("m2 + m_ad2 cos q2 and I2 + I_ad2 cos q2 must stay positive")


PAPER_ARM = ArmParams()


# -- small linear algebra on parts ----------------------------------------------------


def pack(parts: Sequence[Part], like: Part = 0.0) -> Array:
    """The parts as one array (..., len(parts)), broadcast with each other and ``like``."""
    if type(like) is float and all(type(part) is float for part in parts):
        return np.array(parts, dtype=np.float64)  # one arm: no broadcasting to do
    out = np.empty(np.broadcast(like, *parts).shape + (len(parts),))
    for i, part in enumerate(parts):
        out[..., i] = part
    return out


def pack_matrix(rows: Matrix, like: Part = 0.0) -> Array:
    """A matrix of parts as one array (..., rows, columns); None entries are 0."""
    entries = [e for row in rows for e in row if e is not None]
    if type(like) is float and all(type(e) is float for e in entries):
        return np.array([[0.0 if e is None else e for e in row] for row in rows],
                        dtype=np.float64)
    shape = np.broadcast(like, *entries).shape + (len(rows), len(rows[0]))
    out = np.empty(shape) if len(entries) == shape[-2] * shape[-1] else np.zeros(shape)
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            if entry is not None:
                out[..., i, j] = entry
    return out


def matvec(rows: Matrix, v: Sequence[Part]) -> list[Part]:
    """M v for a matrix of parts and a vector of parts, summed left to right."""
    out: list[Part] = []
    for row in rows:
        acc: Part = None
        for m, vj in zip(row, v, strict=True):
            if m is not None:
                acc = m * vj if acc is None else acc + m * vj
        out.append(0.0 if acc is None else acc)
    return out


def rmatvec(rows: Matrix, v: Sequence[Part]) -> list[Part]:
    """M^T v for a matrix of parts and a vector of parts."""
    return matvec(tuple(zip(*rows, strict=True)), v)


def components(a: ArrayLike, copy: bool = True) -> list[Part]:
    """The components a[..., i] of an array along its last axis (floats for a vector).

    For a batch: contiguous copies (one copy for all; worth it for parts used many
    times), or strided views with copy=False (for parts used once or twice).
    """
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        return a.tolist()  # one arm: float arithmetic, the same IEEE operations
    if not copy:
        return [a[..., i] for i in range(a.shape[-1])]
    return list(np.moveaxis(a, -1, 0).copy())


def apply(f: Any, *args: Part) -> Part:
    """f(*args) for a numpy function f; a float when no argument is an array (one arm)."""
    out = f(*args)
    return out if isinstance(out, np.ndarray) else float(out)


def cos(v: Part) -> Part:
    """np.cos, a float for a float."""
    return apply(np.cos, v)


def sin(v: Part) -> Part:
    """np.sin, a float for a float."""
    return apply(np.sin, v)


# -- the model, on parts ---------------------------------------------------------------


def _parameter_parts(c2: Part, s2: Part,
                     arm: ArmParams) -> tuple[tuple[Part, ...], tuple[Part, ...]]:
    """True (a1, a2, a3, b1, b2) at q (section 5), and the q2-derivatives of a1, a2, a3."""
    if arm.configuration_dependent:
        # m2* = m2 + m_ad2 cos q2, I2* = I2 + I_ad2 cos q2, b2 |cos q2|
        m2s, i2s = arm.m2 + arm.m_ad2 * c2, arm.I2 + arm.I_ad2 * c2
        dm2s, di2s = -arm.m_ad2 * s2, -arm.I_ad2 * s2
        b2 = arm.b2 * abs(c2)
    else:
        m2s, i2s = arm.m2 + arm.m_ad2, arm.I2 + arm.I_ad2
        dm2s = di2s = 0.0
        b2 = arm.b2
    m1s, i1s = arm.m1 + arm.m_ad1, arm.I1 + arm.I_ad1
    arm2, lc2_2, l1_lc2 = arm.L1**2 + arm.Lc2**2, arm.Lc2**2, arm.L1 * arm.Lc2
    a = (m2s * arm2 + (m1s * arm.Lc1**2 + i1s) + i2s, m2s * lc2_2 + i2s, m2s * l1_lc2, arm.b1, b2)
    da = (dm2s * arm2 + di2s, dm2s * lc2_2 + di2s, dm2s * l1_lc2)
    return a, da


def _inertia_parts(a1: Part, a2: Part, a3: Part, c2: Part) -> Matrix:
    """H*(q) of (33) with h12 = a2 + a3 cos q2 (MODEL.md 4)."""
    a3_c2 = a3 * c2
    h12 = a2 + a3_c2
    return ((a1 + 2.0 * a3_c2, h12), (h12, a2))


def _coriolis_parts(a3: Part, da: Sequence[Part], c2: Part, s2: Part, dq1: Part,
                    dq2: Part) -> Matrix:
    """C*(q, dq) from the Christoffel symbols of H*(q) (MODEL.md 4); da = d(a1, a2, a3)/dq2.

    With h11', h12', h22' the q2-derivatives of H*:
    C = [[h11'/2 dq2, h11'/2 dq1 + h12' dq2], [-h11'/2 dq1, h22'/2 dq2]].
    """
    da3_c2, a3_s2 = da[2] * c2, a3 * s2
    half_dh11 = 0.5 * (da[0] + 2.0 * (da3_c2 - a3_s2))
    dh12 = da[1] + da3_c2 - a3_s2
    dh22 = da[1]
    half_dh11_dq1 = half_dh11 * dq1
    return ((half_dh11 * dq2, half_dh11_dq1 + dh12 * dq2), (-half_dh11_dq1, 0.5 * dh22 * dq2))


def _normal_jacobian_parts(c2: Part, arm: ArmParams) -> Matrix:
    """Rows J1n = (Lc1, 0), J2n = (L1 cos q2 + Lc2, Lc2): n_i . dp_i = J_in . dq."""
    return ((arm.Lc1, None), (arm.L1 * c2 + arm.Lc2, arm.Lc2))


def _link_directions(q1: Part, c2: Part, s2: Part) -> tuple[Part, Part, Part, Part]:
    """cos, sin of theta_1 = q1 and theta_2 = q1 + q2 (MODEL.md 1), by the sum formulas."""
    c1, s1 = cos(q1), sin(q1)
    return c1, s1, c1 * c2 - s1 * s2, s1 * c2 + c1 * s2


def _normal_parts(directions: Sequence[Part]) -> Matrix:
    """In-plane unit normals n_i = (-sin theta_i, cos theta_i, 0) of the links."""
    c1, s1, c12, s12 = directions
    return ((-s1, c1, None), (-s12, c12, None))


def _drag_parts(b: Sequence[Part], jn: Matrix, normals: Matrix, dq: Sequence[Part],
                u_fluid: Array) -> list[Part]:
    """D = sum_i J_in^T b_i v_i |v_i|, v_i = n_i . (dp_i/dt - u_fluid_i) (eq. 10-12)."""
    u_normal = [matvec((n_i,), components(u_fluid[..., i, :], copy=False))[0]
                for i, n_i in enumerate(normals)]
    v = [jv - un for jv, un in zip(matvec(jn, dq), u_normal, strict=True)]
    force = [b_i * v_i * abs(v_i) for b_i, v_i in zip(b, v, strict=True)]
    return rmatvec(jn, force)


# -- the model, as arrays --------------------------------------------------------------


def actual_parameters(q: ArrayLike, arm: ArmParams) -> Array:
    """The true (a1, a2, a3, b1, b2) at q (section 5), shape (..., 5)."""
    c2, s2 = _trig(q)
    return pack(_parameter_parts(c2, s2, arm)[0], like=c2)


def _trig(q: ArrayLike) -> tuple[Part, Part]:
    """(cos q2, sin q2)."""
    q2 = components(q)[1]
    return cos(q2), sin(q2)


def inertia_from_parameters(a: ArrayLike, q: ArrayLike) -> Array:
    """H*(q) of (33) with h12 = a2 + a3 cos q2 (MODEL.md 4), shape (..., 2, 2)."""
    c2, _ = _trig(q)
    a1, a2, a3 = components(a)[:3]
    return pack_matrix(_inertia_parts(a1, a2, a3, c2), like=c2)


def coriolis_from_parameters(a: ArrayLike, da: ArrayLike, q: ArrayLike, dq: ArrayLike) -> Array:
    """C*(q, dq) from the Christoffel symbols of H*(q) (MODEL.md 4), shape (..., 2, 2).

    ``da`` holds the q2-derivatives of (a1, a2, a3); zero for constant parameters.
    """
    c2, s2 = _trig(q)
    dq1, dq2 = components(dq)
    return pack_matrix(_coriolis_parts(components(a)[2], components(da), c2, s2, dq1, dq2),
                       like=c2)


def inertia(q: ArrayLike, arm: ArmParams) -> Array:
    """H*(q) with the true, configuration-dependent parameters, shape (..., 2, 2)."""
    c2, s2 = _trig(q)
    a = _parameter_parts(c2, s2, arm)[0]
    return pack_matrix(_inertia_parts(a[0], a[1], a[2], c2), like=c2)


def coriolis(q: ArrayLike, dq: ArrayLike, arm: ArmParams) -> Array:
    """C*(q, dq) with the true parameters, shape (..., 2, 2)."""
    c2, s2 = _trig(q)
    a, da = _parameter_parts(c2, s2, arm)
    dq1, dq2 = components(dq)
    return pack_matrix(_coriolis_parts(a[2], da, c2, s2, dq1, dq2), like=c2)


def normal_jacobian(q: ArrayLike, arm: ArmParams) -> Array:
    """Rows J1n = (Lc1, 0), J2n = (L1 cos q2 + Lc2, Lc2): n_i . dp_i = J_in . dq, (..., 2, 2)."""
    c2, _ = _trig(q)
    return pack_matrix(_normal_jacobian_parts(c2, arm), like=c2)


def link_normals(q: ArrayLike) -> Array:
    """In-plane unit normals n_i = (-sin theta_i, cos theta_i, 0) of the links, (..., 2, 3)."""
    q1, q2 = components(q)
    return pack_matrix(_normal_parts(_link_directions(q1, cos(q2), sin(q2))), like=q1)


def drag_from_parameters(
    b: ArrayLike, q: ArrayLike, dq: ArrayLike, u_fluid: ArrayLike, arm: ArmParams
) -> Array:
    """D = sum_i J_in^T b_i v_i |v_i| (eq. 11, 12 by virtual work; MODEL.md 4), (..., 2).

    v_i = n_i . (dp_i/dt - u_fluid_i) is the cross-flow relative velocity (eq. 10)
    at the centroid of link i; ``b`` is (b1, b2) in N s^2/m^2.
    """
    q1, q2 = components(q)
    c2, s2 = cos(q2), sin(q2)
    d = _drag_parts(components(b), _normal_jacobian_parts(c2, arm),
                    _normal_parts(_link_directions(q1, c2, s2)),
                    components(dq), np.asarray(u_fluid, dtype=np.float64))
    return pack(d, like=c2)


def drag(q: ArrayLike, dq: ArrayLike, u_fluid: ArrayLike, arm: ArmParams) -> Array:
    """D with the true drag coefficients b1, b2 |cos q2|, N m, (..., 2)."""
    return drag_from_parameters(actual_parameters(q, arm)[..., 3:], q, dq, u_fluid, arm)


def joint_acceleration(
    q: ArrayLike, dq: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, arm: ArmParams
) -> Array:
    """ddq solving H* ddq = tau - C* dq - D (eq. 32), rad/s^2, (..., 2)."""
    q1, q2 = components(q, copy=False)
    dq_parts = components(dq)
    c2, s2 = cos(q2), sin(q2)
    a, da = _parameter_parts(c2, s2, arm)
    c_dq = matvec(_coriolis_parts(a[2], da, c2, s2, *dq_parts), dq_parts)
    d = _drag_parts(a[3:], _normal_jacobian_parts(c2, arm),
                    _normal_parts(_link_directions(q1, c2, s2)), dq_parts,
                    np.asarray(u_fluid, dtype=np.float64))
    rhs = [tau_i - c_i - d_i for tau_i, c_i, d_i in zip(components(tau, copy=False), c_dq, d,
                                                              strict=True)]
    h_rows = _inertia_parts(a[0], a[1], a[2], c2)
    if all(type(e) is float for row in h_rows for e in row):  # one arm: LAPACK, as always
        h = pack_matrix(h_rows, like=c2)
        return cast(Array, np.linalg.solve(h, pack(rhs, like=c2)[..., None])[..., 0])
    return pack(_solve_2x2(h_rows, rhs), like=c2)


def _solve_2x2(h: Sequence[Sequence[Part]], rhs: Sequence[Part]) -> list[Part]:
    """x solving H x = rhs for a batch of 2x2 symmetric positive definite H, on parts:
    Gaussian elimination without pivoting (h11 > 0 and the Schur complement
    h22 - h21 h12 / h11 > 0 for H > 0), elementwise; np.linalg.solve's batched LAPACK
    calls cost ten times its arithmetic on 2x2 systems."""
    (h11, h12), (h21, h22) = h
    l21 = h21 / h11
    x2 = (rhs[1] - l21 * rhs[0]) / (h22 - l21 * h12)
    return [(rhs[0] - h12 * x2) / h11, x2]


def state_derivative(x: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, arm: ArmParams) -> Array:
    """dx/dt = (dq, ddq) for x = (q, dq), (..., 4)."""
    x = np.asarray(x, dtype=np.float64)
    q, dq = x[..., :2], x[..., 2:]
    return np.concatenate((dq, joint_acceleration(q, dq, tau, u_fluid, arm)), axis=-1)


def step(x: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, dt: float, arm: ArmParams) -> Array:
    """One classical RK4 step of length dt (s), tau and u_fluid held over it, (..., 4)."""
    x = np.asarray(x, dtype=np.float64)
    k1 = state_derivative(x, tau, u_fluid, arm)
    k2 = state_derivative(x + 0.5 * dt * k1, tau, u_fluid, arm)
    k3 = state_derivative(x + 0.5 * dt * k2, tau, u_fluid, arm)
    k4 = state_derivative(x + dt * k3, tau, u_fluid, arm)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def kinetic_energy(q: ArrayLike, dq: ArrayLike, arm: ArmParams) -> Array:
    """T = 1/2 dq^T H*(q) dq, J, (...)."""
    dq = np.asarray(dq, dtype=np.float64)
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, inertia(q, arm), dq)


def centroids(q: ArrayLike, arm: ArmParams) -> Array:
    """World positions p1, p2 of the link centroids (MODEL.md 1), m, (..., 2, 3)."""
    return _points_along_links(q, arm, arm.Lc1, arm.Lc2)


def end_effector(q: ArrayLike, arm: ArmParams) -> Array:
    """World position of the end effector, m, (..., 3)."""
    return _points_along_links(q, arm, arm.L1, arm.L2)[..., 1, :]


def _points_along_links(q: ArrayLike, arm: ArmParams, d1: Part, d2: Part) -> Array:
    """Points at distance d1 along link 1 and d2 along link 2, (..., 2, 3)."""
    q1, q2 = components(q)
    c1, s1, c12, s12 = _link_directions(q1, cos(q2), sin(q2))
    bx, by, bz = components(arm.base, copy=False)
    return pack_matrix(
        ((bx + d1 * c1, by + d1 * s1, bz), (bx + (arm.L1 * c1 + d2 * c12),
                                            by + (arm.L1 * s1 + d2 * s12), bz)),
        like=q1)


def hydro_points(q: ArrayLike, arm: ArmParams) -> Array:
    """Where the plant needs the water's velocity: the centroids (lumped model), (..., 2, 3)."""
    return centroids(q, arm)
