"""Invariants of the two-link arm (MODEL.md sections 1, 2, 4; paper eq. 32, 33)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_sim.model import paper_arm

PAPER_ARM = paper_arm.ArmParams()
CONSTANT_ARM = paper_arm.ArmParams(configuration_dependent=False)
ARMS = pytest.mark.parametrize("arm", [PAPER_ARM, CONSTANT_ARM], ids=["config_dep", "constant"])
STILL = np.zeros((2, 3))
DT = 1e-3


def _random_state(rng: np.random.Generator, n: int | None = None) -> tuple[np.ndarray, ...]:
    """Random joint angles over the whole circle and rates up to 2 rad/s."""
    shape = (2,) if n is None else (n, 2)
    return rng.uniform(-math.pi, math.pi, shape), rng.uniform(-2.0, 2.0, shape)


def _rk4_energies(x: np.ndarray, arm: paper_arm.ArmParams, steps: int) -> np.ndarray:
    """T at each step of unforced RK4 runs in still water from x (B, 4), shape (steps + 1, B)."""
    tau, still = np.zeros(x.shape[:-1] + (2,)), np.zeros(x.shape[:-1] + (2, 3))
    energies = [paper_arm.kinetic_energy(x[..., :2], x[..., 2:], arm)]
    for _ in range(steps):
        x = paper_arm.step(x, tau, still, DT, arm)
        energies.append(paper_arm.kinetic_energy(x[..., :2], x[..., 2:], arm))
    return np.array(energies)


@ARMS
def test_inertia_symmetric_positive_definite(arm: paper_arm.ArmParams) -> None:
    """H*(q) = H*(q)^T > 0 for any q (the paper's h12 = a2 + 2 a3 cos q2 is not symmetric)."""
    rng = np.random.default_rng(10)
    q, _ = _random_state(rng, 500)
    h = paper_arm.inertia(q, arm)
    assert_allclose(h, np.swapaxes(h, -1, -2), rtol=0, atol=0)  # h12 computed once, put twice
    # Measured smallest eigenvalue: 0.113 kg m^2; require a clear margin above zero.
    assert np.min(np.linalg.eigvalsh(h)) > 1e-3


@ARMS
def test_inertia_matches_link_kinetic_energy(arm: paper_arm.ArmParams) -> None:
    """1/2 dq^T H dq = sum_i 1/2 m_i* |dp_i|^2 + 1/2 I_i* omega_i^2, from the centroids."""
    rng = np.random.default_rng(11)
    q, dq = _random_state(rng, 20)
    shape = np.cos(q[:, 1]) if arm.configuration_dependent else np.ones(len(q))
    m1, i1 = arm.m1 + arm.m_ad1, arm.I1 + arm.I_ad1
    m2, i2 = arm.m2 + arm.m_ad2 * shape, arm.I2 + arm.I_ad2 * shape
    h = 1e-5
    dp = (paper_arm.centroids(q + h * dq, arm) - paper_arm.centroids(q - h * dq, arm)) / (2.0 * h)
    energy = 0.5 * (m1 * np.sum(dp[:, 0] ** 2, -1) + i1 * dq[:, 0] ** 2
                    + m2 * np.sum(dp[:, 1] ** 2, -1) + i2 * (dq[:, 0] + dq[:, 1]) ** 2)
    # Measured relative error 1.9e-10 (central differences, h = 1e-5). The paper's h12 misprint
    # changes T by a3 cos q2 dq1 dq2: up to 2.2 T on these states.
    assert_allclose(paper_arm.kinetic_energy(q, dq, arm), energy, rtol=1e-8)


def _finite_difference_dh(q: np.ndarray, dq: np.ndarray, arm: paper_arm.ArmParams) -> np.ndarray:
    """dH/dt = dH/dq . dq by central differences along dq."""
    h = 1e-5
    return (paper_arm.inertia(q + h * dq, arm) - paper_arm.inertia(q - h * dq, arm)) / (2.0 * h)


@ARMS
def test_dh_minus_2c_is_skew_symmetric(arm: paper_arm.ArmParams) -> None:
    """N = dH/dt - 2C satisfies N + N^T = 0 (property (20) of the Lyapunov argument)."""
    rng = np.random.default_rng(12)
    q, dq = _random_state(rng, 200)
    n = _finite_difference_dh(q, dq, arm) - 2.0 * paper_arm.coriolis(q, dq, arm)
    # Entries of N reach 3.8; measured |N + N^T| <= 5.8e-10 (difference error). Dropping the
    # q2-derivatives of a1, a2, a3 breaks it by m_ad2 (L1^2 + Lc2^2) sin q2 dq2 ~ 0.4.
    assert np.max(np.abs(n)) > 0.1
    assert_allclose(n + np.swapaxes(n, -1, -2), 0.0, rtol=0, atol=1e-8)


@ARMS
def test_coriolis_vector_is_lagrangian(arm: paper_arm.ArmParams) -> None:
    """C dq = dH/dt dq - 1/2 d(dq^T H dq)/dq: C comes from the Christoffel symbols."""
    rng = np.random.default_rng(13)
    q, dq = _random_state(rng, 100)
    h = 1e-5
    grad = np.empty_like(q)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        grad[:, j] = (paper_arm.kinetic_energy(q + e, dq, arm)
                      - paper_arm.kinetic_energy(q - e, dq, arm)) / (2.0 * h)
    expected = np.einsum("kij,kj->ki", _finite_difference_dh(q, dq, arm), dq) - grad
    actual = np.einsum("kij,kj->ki", paper_arm.coriolis(q, dq, arm), dq)
    # Terms reach 7.3 N m; measured error 5.7e-10. A skew-symmetric term added to C passes the
    # test above but fails here.
    assert_allclose(actual, expected, rtol=0, atol=1e-8)


@pytest.mark.parametrize("arm", [paper_arm.ArmParams(b1=0.0, b2=0.0),
                                 paper_arm.ArmParams(b1=0.0, b2=0.0,
                                                     configuration_dependent=False)],
                         ids=["config_dep", "constant"])
def test_energy_conserved_without_drag_and_torque(arm: paper_arm.ArmParams) -> None:
    """tau = 0, D = 0: T = 1/2 dq^T H dq is conserved (RK4, dt = 1 ms, 2 s, 8 random states)."""
    q, dq = _random_state(np.random.default_rng(20), 8)
    energies = _rk4_energies(np.concatenate((q, dq), -1), arm, 2000)
    # Measured relative drift over these states: 1.0e-11 (configuration dependent), 1.6e-11
    # (constant). A C without the q2-derivatives of a1, a2, a3 drifts by 0.6.
    assert_allclose(energies, np.broadcast_to(energies[0], energies.shape), rtol=1e-9)


def test_drag_never_adds_energy_in_still_water() -> None:
    """Drag on, tau = 0, fluid at rest: T never rises over a step, and falls overall."""
    q, dq = _random_state(np.random.default_rng(30), 8)
    energies = _rk4_energies(np.concatenate((q, dq), -1), PAPER_ARM, 2000)
    # Measured: every step removes >= 2.5e-6 J, far above RK4's ~1e-14 J error on T per step,
    # so no slack is needed; T falls by >= 2.1 % over the 2 s.
    assert np.all(np.diff(energies, axis=0) < 0.0)
    assert np.all(energies[-1] < 0.99 * energies[0])


@ARMS
def test_drag_is_dissipative_in_still_water(arm: paper_arm.ArmParams) -> None:
    """dq . D = sum_i b_i |v_i|^3 >= 0 without fluid motion, and > 0 when the arm moves."""
    rng = np.random.default_rng(40)
    q, dq = _random_state(rng, 500)
    d = paper_arm.drag(q, dq, np.zeros((500, 2, 3)), arm)
    power = np.sum(dq * d, -1)
    v = np.einsum("kij,kj->ki", paper_arm.normal_jacobian(q, arm), dq)
    b = paper_arm.actual_parameters(q, arm)[:, 3:]
    assert_allclose(power, np.sum(b * np.abs(v) ** 3, -1), rtol=1e-12)
    assert np.all(power > 0.0)


def test_drag_hand_value_in_a_current() -> None:
    """Arm along +y at rest in u_c = 0.5 m/s along +x: D = J^T b v|v| with v_i = 0.5 m/s."""
    q = np.array([math.pi / 2.0, 0.0])
    current = np.tile([0.5, 0.0, 0.0], (2, 1))
    d = paper_arm.drag(q, np.zeros(2), current, PAPER_ARM)
    # n_i = (-1, 0), v_i = n_i . (0 - u_c) = 0.5; b2 = 0.34 |cos 0|; levers Lc1, L1 + Lc2, Lc2.
    expected = (0.25 * 1.17 * 0.25 + 0.7 * 0.34 * 0.25, 0.2 * 0.34 * 0.25)
    assert_allclose(d, expected, rtol=1e-13)


def test_current_pushes_the_arm_downstream() -> None:
    """From rest, tau = 0, a current along +x does positive work and carries the tip along +x."""
    x = np.array([math.pi / 2.0, 0.0, 0.0, 0.0])
    current = np.tile([0.5, 0.0, 0.0], (2, 1))
    tip0 = paper_arm.end_effector(x[:2], PAPER_ARM)
    for _ in range(200):
        x = paper_arm.step(x, np.zeros(2), current, DT, PAPER_ARM)
    tip = paper_arm.end_effector(x[:2], PAPER_ARM)
    # Link 1 turns clockwise (toward +x); the tip moves a few mm in 0.2 s.
    assert x[2] < 0.0
    assert tip[0] - tip0[0] > 1e-4
    assert paper_arm.kinetic_energy(x[:2], x[2:], PAPER_ARM) > 0.0


@ARMS
def test_normal_jacobian_gives_the_normal_centroid_velocity(arm: paper_arm.ArmParams) -> None:
    """J_in . dq = n_i . dp_i/dt, with dp_i/dt by central differences of the centroids."""
    rng = np.random.default_rng(50)
    q, dq = _random_state(rng, 200)
    h = 1e-5
    dp = (paper_arm.centroids(q + h * dq, arm) - paper_arm.centroids(q - h * dq, arm)) / (2.0 * h)
    normal = np.sum(paper_arm.link_normals(q) * dp, -1)
    # Speeds are O(1) m/s; measured error 1.8e-10. L1 + L2 or L2 levers miss by O(0.1).
    assert_allclose(np.einsum("kij,kj->ki", paper_arm.normal_jacobian(q, arm), dq), normal,
                    rtol=0, atol=1e-8)
    # n_i are unit vectors orthogonal to the link directions theta_1 = q1, theta_2 = q1 + q2.
    theta = np.stack((q[:, 0], q[:, 0] + q[:, 1]), -1)
    direction = np.stack((np.cos(theta), np.sin(theta), np.zeros_like(theta)), -1)
    assert_allclose(np.sum(paper_arm.link_normals(q) * direction, -1), 0.0, rtol=0, atol=1e-15)
    assert_allclose(np.linalg.norm(paper_arm.link_normals(q), axis=-1), 1.0, rtol=1e-15)


def test_actual_parameters_at_q2_zero_from_table_1() -> None:
    """m1* = 10, I1* = 0.272, m2* = 6.5, I2* = 0.107 at q2 = 0 give a1..a3; b = (1.17, 0.34)."""
    m1s, i1s, m2s, i2s = 8.0 + 2.0, 0.172 + 0.1, 5.0 + 1.5, 0.067 + 0.04
    l1, lc1, lc2 = 0.5, 0.25, 0.2
    expected = (m1s * lc1**2 + m2s * (l1**2 + lc2**2) + i1s + i2s,
                m2s * lc2**2 + i2s, m2s * l1 * lc2, 1.17, 0.34)
    assert_allclose(expected, (2.889, 0.367, 0.65, 1.17, 0.34), rtol=1e-14)
    for q1 in (0.0, 1.3, -2.0):
        assert_allclose(paper_arm.actual_parameters([q1, 0.0], PAPER_ARM), expected, rtol=1e-14)


def test_actual_parameters_follow_cos_q2() -> None:
    """m2*, I2* vary as cos q2 and b2 as |cos q2|; the constant arm keeps the q2 = 0 values."""
    rng = np.random.default_rng(60)
    q = rng.uniform(-math.pi, math.pi, (50, 2))
    c2 = np.cos(q[:, 1])
    m2s, i2s = 5.0 + 1.5 * c2, 0.067 + 0.04 * c2
    expected = np.stack((10.0 * 0.0625 + m2s * 0.29 + 0.272 + i2s, m2s * 0.04 + i2s,
                         m2s * 0.1, np.full_like(c2, 1.17), 0.34 * np.abs(c2)), -1)
    assert_allclose(paper_arm.actual_parameters(q, PAPER_ARM), expected, rtol=1e-13, atol=1e-16)
    assert_allclose(paper_arm.actual_parameters(q, CONSTANT_ARM),
                    np.broadcast_to((2.889, 0.367, 0.65, 1.17, 0.34), (50, 5)), rtol=1e-14)


def test_end_effector_and_centroids_at_known_poses() -> None:
    """q = 0: tip at base + (0.9, 0, 0); q = (pi/2, -pi/2): tip at base + (0.4, 0.5, 0)."""
    base = np.array(PAPER_ARM.base)
    assert_allclose(paper_arm.end_effector([0.0, 0.0], PAPER_ARM), base + (0.9, 0.0, 0.0),
                    rtol=0, atol=1e-15)
    assert_allclose(paper_arm.end_effector([math.pi / 2, -math.pi / 2], PAPER_ARM),
                    base + (0.4, 0.5, 0.0), rtol=0, atol=1e-15)
    assert_allclose(paper_arm.centroids([0.0, 0.0], PAPER_ARM),
                    base + np.array([[0.25, 0.0, 0.0], [0.7, 0.0, 0.0]]), rtol=0, atol=1e-15)
    assert_allclose(paper_arm.hydro_points([0.3, 0.4], PAPER_ARM),
                    paper_arm.centroids([0.3, 0.4], PAPER_ARM), rtol=0, atol=0)


@ARMS
def test_batched_dynamics_equal_single_calls(arm: paper_arm.ArmParams) -> None:
    """joint_acceleration and step on (B, 4) equal B single calls to 1e-12."""
    rng = np.random.default_rng(70)
    b = 6
    q, dq = _random_state(rng, b)
    tau = rng.uniform(-5.0, 5.0, (b, 2))
    fluid = rng.uniform(-0.6, 0.6, (b, 2, 3))
    x = np.concatenate((q, dq), -1)
    acc = paper_arm.joint_acceleration(q, dq, tau, fluid, arm)
    nxt = paper_arm.step(x, tau, fluid, DT, arm)
    assert acc.shape == (b, 2)
    assert nxt.shape == (b, 4)
    for i in range(b):
        assert_allclose(acc[i], paper_arm.joint_acceleration(q[i], dq[i], tau[i], fluid[i], arm),
                        rtol=0, atol=1e-12)
        assert_allclose(nxt[i], paper_arm.step(x[i], tau[i], fluid[i], DT, arm),
                        rtol=0, atol=1e-12)


@ARMS
def test_joint_acceleration_solves_the_equation_of_motion(arm: paper_arm.ArmParams) -> None:
    """H ddq + C dq + D = tau at the returned ddq."""
    rng = np.random.default_rng(71)
    q, dq = _random_state(rng, 50)
    tau = rng.uniform(-5.0, 5.0, (50, 2))
    fluid = rng.uniform(-0.6, 0.6, (50, 2, 3))
    ddq = paper_arm.joint_acceleration(q, dq, tau, fluid, arm)
    lhs = (np.einsum("kij,kj->ki", paper_arm.inertia(q, arm), ddq)
           + np.einsum("kij,kj->ki", paper_arm.coriolis(q, dq, arm), dq)
           + paper_arm.drag(q, dq, fluid, arm))
    assert_allclose(lhs, tau, rtol=0, atol=1e-12)


def test_rk4_is_fourth_order() -> None:
    """Halving dt shrinks the error at a fixed time by ~2^4 (classical RK4 is 4th order)."""
    rng = np.random.default_rng(72)
    q, dq = _random_state(rng)
    x = np.concatenate((q, dq))
    tau, fluid = np.array([1.0, -0.5]), np.full((2, 3), 0.3)

    def run(dt: float, n: int) -> np.ndarray:
        y = x
        for _ in range(n):
            y = paper_arm.step(y, tau, fluid, dt, PAPER_ARM)
        return y

    reference = run(0.1 / 64, 64)
    e1 = np.linalg.norm(run(0.1, 1) - reference)
    e2 = np.linalg.norm(run(0.05, 2) - reference)
    # Global error O(dt^4): ratio ~16; midpoint would give ~4, forward Euler ~2.
    assert 10.0 < e1 / e2 < 40.0


@pytest.mark.parametrize(
    "kwargs",
    [{"m1": 0.0}, {"L2": -0.4}, {"b1": -1.0}, {"I1": math.nan}, {"base": (0.0, 0.0)},
     {"m_ad2": 6.0}],
)
def test_invalid_arm_raises(kwargs: dict[str, object]) -> None:
    """Non-physical arms are refused at construction."""
    with pytest.raises(ValueError):
        paper_arm.ArmParams(**kwargs)  # type: ignore[arg-type]
