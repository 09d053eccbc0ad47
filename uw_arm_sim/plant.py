"""The two-link undersea arm of the paper case (MODEL.md sections 1, 2, 4; eq. 32, 33).

Pure numpy. State ``x = (q1, q2, dq1, dq2)`` in rad and rad/s. Every function
broadcasts over leading batch dimensions: ``q`` and ``dq`` are ``(..., 2)``,
``x`` is ``(..., 4)``, fluid velocities are ``(..., 2, 3)`` (one row per link).
The model is H*(q) ddq + C*(q, dq) dq + D = tau, with no gravity term since the
joint axes are vertical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ArmParams:
    """Table 1, the base and the true added mass, inertia and drag (section 5)."""

    m1: float = 8.0  #: kg
    m2: float = 5.0  #: kg
    I1: float = 0.172  #: kg m^2, about the centroid
    I2: float = 0.067  #: kg m^2
    r1: float = 0.05  #: m
    r2: float = 0.03  #: m
    L1: float = 0.5  #: m
    L2: float = 0.4  #: m
    Lc1: float = 0.25  #: m
    Lc2: float = 0.2  #: m
    base: tuple[float, float, float] = (0.0, 0.0, -5.0)  #: m, on the seabed
    m_ad1: float = 2.0  #: added mass of link 1, kg
    m_ad2: float = 1.5  #: added mass of link 2 is m_ad2 cos q2, kg
    I_ad1: float = 0.1  #: added inertia of link 1, kg m^2
    I_ad2: float = 0.04  #: added inertia of link 2 is I_ad2 cos q2, kg m^2
    b1: float = 1.17  #: drag coefficient of link 1, N s^2/m^2
    b2: float = 0.34  #: drag coefficient of link 2 is b2 |cos q2|, N s^2/m^2
    #: False holds m_ad2, I_ad2, b2 constant (as if cos q2 = 1): the model the
    #: controller's regressor matches exactly.
    configuration_dependent: bool = True

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "L1", "L2"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("I1", "I2", "r1", "r2", "Lc1", "Lc2", "b1", "b2", "m_ad1", "I_ad1"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if len(self.base) != 3 or not all(math.isfinite(b) for b in self.base):
            raise ValueError(f"base must be 3 finite numbers, got {self.base!r}")
        if self.m2 - abs(self.m_ad2) <= 0.0 or self.I2 - abs(self.I_ad2) < 0.0:
            raise ValueError("m2 + m_ad2 cos q2 and I2 + I_ad2 cos q2 must stay positive")


PAPER_ARM = ArmParams()


def actual_parameters(q: ArrayLike, arm: ArmParams) -> Array:
    """The true (a1, a2, a3, b1, b2) at q (section 5), shape (..., 5)."""
    return _parameters_and_slopes(np.asarray(q, dtype=np.float64), arm)[0]


def _parameters_and_slopes(q: Array, arm: ArmParams) -> tuple[Array, Array]:
    """(a1, a2, a3, b1, b2) at q and the q2-derivatives of a1, a2, a3."""
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    if arm.configuration_dependent:
        shape, dshape, drag_shape = c2, -s2, np.abs(c2)
    else:
        one = np.ones_like(c2)
        shape, dshape, drag_shape = one, np.zeros_like(c2), one
    m1s, i1s = arm.m1 + arm.m_ad1, arm.I1 + arm.I_ad1
    m2s, i2s = arm.m2 + arm.m_ad2 * shape, arm.I2 + arm.I_ad2 * shape
    dm2s, di2s = arm.m_ad2 * dshape, arm.I_ad2 * dshape
    arm2 = arm.L1**2 + arm.Lc2**2
    a = np.stack(
        (
            m1s * arm.Lc1**2 + m2s * arm2 + i1s + i2s,
            m2s * arm.Lc2**2 + i2s,
            m2s * arm.L1 * arm.Lc2,
            np.full_like(c2, arm.b1),
            arm.b2 * drag_shape,
        ),
        axis=-1,
    )
    da = np.stack((dm2s * arm2 + di2s, dm2s * arm.Lc2**2 + di2s, dm2s * arm.L1 * arm.Lc2), -1)
    return a, da


def inertia_from_parameters(a: ArrayLike, q: ArrayLike) -> Array:
    """H*(q) of (33) with h12 = a2 + a3 cos q2 (MODEL.md 4), shape (..., 2, 2)."""
    a, q = np.asarray(a, dtype=np.float64), np.asarray(q, dtype=np.float64)
    c2 = np.cos(q[..., 1])
    h11 = a[..., 0] + 2.0 * a[..., 2] * c2
    h12 = a[..., 1] + a[..., 2] * c2
    h22 = np.broadcast_to(a[..., 1], h11.shape)
    return np.stack((np.stack((h11, h12), -1), np.stack((h12, h22), -1)), -2)


def coriolis_from_parameters(a: ArrayLike, da: ArrayLike, q: ArrayLike, dq: ArrayLike) -> Array:
    """C*(q, dq) from the Christoffel symbols of H*(q) (MODEL.md 4), shape (..., 2, 2).

    ``da`` holds the q2-derivatives of (a1, a2, a3); zero for constant parameters.
    """
    a, da = np.asarray(a, dtype=np.float64), np.asarray(da, dtype=np.float64)
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    c2, s2 = np.cos(q[..., 1]), np.sin(q[..., 1])
    dh11 = da[..., 0] + 2.0 * (da[..., 2] * c2 - a[..., 2] * s2)
    dh12 = da[..., 1] + da[..., 2] * c2 - a[..., 2] * s2
    dh22 = da[..., 1]
    dq1, dq2 = dq[..., 0], dq[..., 1]
    row1 = np.stack((0.5 * dh11 * dq2, 0.5 * dh11 * dq1 + dh12 * dq2), -1)
    row2 = np.stack((-0.5 * dh11 * dq1, 0.5 * dh22 * dq2), -1)
    return np.stack((row1, row2), -2)


def inertia(q: ArrayLike, arm: ArmParams) -> Array:
    """H*(q) with the true, configuration-dependent parameters, shape (..., 2, 2)."""
    q = np.asarray(q, dtype=np.float64)
    return inertia_from_parameters(_parameters_and_slopes(q, arm)[0], q)


def coriolis(q: ArrayLike, dq: ArrayLike, arm: ArmParams) -> Array:
    """C*(q, dq) with the true parameters, shape (..., 2, 2)."""
    q = np.asarray(q, dtype=np.float64)
    a, da = _parameters_and_slopes(q, arm)
    return coriolis_from_parameters(a, da, q, dq)


def normal_jacobian(q: ArrayLike, arm: ArmParams) -> Array:
    """Rows J1n = (Lc1, 0), J2n = (L1 cos q2 + Lc2, Lc2): n_i . dp_i = J_in . dq, (..., 2, 2)."""
    q = np.asarray(q, dtype=np.float64)
    c2 = np.cos(q[..., 1])
    row1 = np.stack((np.full_like(c2, arm.Lc1), np.zeros_like(c2)), -1)
    row2 = np.stack((arm.L1 * c2 + arm.Lc2, np.full_like(c2, arm.Lc2)), -1)
    return np.stack((row1, row2), -2)


def link_normals(q: ArrayLike) -> Array:
    """In-plane unit normals n_i = (-sin theta_i, cos theta_i, 0) of the links, (..., 2, 3)."""
    q = np.asarray(q, dtype=np.float64)
    theta = np.stack((q[..., 0], q[..., 0] + q[..., 1]), -1)
    return np.stack((-np.sin(theta), np.cos(theta), np.zeros_like(theta)), -1)


def drag_from_parameters(
    b: ArrayLike, q: ArrayLike, dq: ArrayLike, u_fluid: ArrayLike, arm: ArmParams
) -> Array:
    """D = sum_i J_in^T b_i v_i |v_i| (eq. 11, 12 by virtual work; MODEL.md 4), (..., 2).

    v_i = n_i . (dp_i/dt - u_fluid_i) is the cross-flow relative velocity (eq. 10)
    at the centroid of link i; ``b`` is (b1, b2) in N s^2/m^2.
    """
    b = np.asarray(b, dtype=np.float64)
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    jn = normal_jacobian(q, arm)
    u_normal = np.sum(link_normals(q) * np.asarray(u_fluid, dtype=np.float64), axis=-1)
    v = (jn @ dq[..., None])[..., 0] - u_normal
    force = b * v * np.abs(v)
    return (np.swapaxes(jn, -1, -2) @ force[..., None])[..., 0]


def drag(q: ArrayLike, dq: ArrayLike, u_fluid: ArrayLike, arm: ArmParams) -> Array:
    """D with the true drag coefficients b1, b2 |cos q2|, N m, (..., 2)."""
    q = np.asarray(q, dtype=np.float64)
    b = _parameters_and_slopes(q, arm)[0][..., 3:]
    return drag_from_parameters(b, q, dq, u_fluid, arm)


def joint_acceleration(
    q: ArrayLike, dq: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, arm: ArmParams
) -> Array:
    """ddq solving H* ddq = tau - C* dq - D (eq. 32), rad/s^2, (..., 2)."""
    q, dq = np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64)
    a, da = _parameters_and_slopes(q, arm)
    h = inertia_from_parameters(a, q)
    c = coriolis_from_parameters(a, da, q, dq)
    rhs = (
        np.asarray(tau, dtype=np.float64)
        - (c @ dq[..., None])[..., 0]
        - drag_from_parameters(a[..., 3:], q, dq, u_fluid, arm)
    )
    return np.linalg.solve(h, rhs[..., None])[..., 0]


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


def _points_along_links(q: ArrayLike, arm: ArmParams, d1: float, d2: float) -> Array:
    """Points at distance d1 along link 1 and d2 along link 2, (..., 2, 3)."""
    q = np.asarray(q, dtype=np.float64)
    t1, t12 = q[..., 0], q[..., 0] + q[..., 1]
    base = np.asarray(arm.base, dtype=np.float64)
    z = np.zeros_like(t1)
    elbow = np.stack((arm.L1 * np.cos(t1), arm.L1 * np.sin(t1), z), -1)
    p1 = np.stack((d1 * np.cos(t1), d1 * np.sin(t1), z), -1)
    p2 = elbow + np.stack((d2 * np.cos(t12), d2 * np.sin(t12), z), -1)
    return base + np.stack((p1, p2), -2)


def hydro_points(q: ArrayLike, arm: ArmParams) -> Array:
    """Where the plant needs the water's velocity: the centroids (lumped model), (..., 2, 3)."""
    return centroids(q, arm)
