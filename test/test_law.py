"""Invariants of the adaptive and robust control law (MODEL.md section 5; eq. 14-34)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import law
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.config import RunParams
from uw_ocean_env import ocean

PAPER = law.ControllerParams()
OTHER_ARM = paper_arm.ArmParams(L1=0.6, L2=0.5, Lc1=0.3, Lc2=0.22)
OTHER = law.ControllerParams(L1=0.6, Lc1=0.3, Lc2=0.22)
GEOMETRIES = pytest.mark.parametrize(("arm", "p"),
                                     [(paper_arm.PAPER_ARM, PAPER), (OTHER_ARM, OTHER)],
                                     ids=["paper", "other"])


def _random_inputs(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """Random q, dq, u_r', u_r'' of the sizes the paper case sees (rad, rad/s, rad/s^2)."""
    return (rng.uniform(-math.pi, math.pi, (n, 2)), rng.uniform(-2.0, 2.0, (n, 2)),
            rng.uniform(-2.0, 2.0, (n, 2)), rng.uniform(-8.0, 8.0, (n, 2)))


@GEOMETRIES
def test_regressor_times_parameters_is_the_model(arm: paper_arm.ArmParams,
                                                 p: law.ControllerParams) -> None:
    """W a = H(a, q) u_r'' + C(a, q, dq) u_r' + D(b, q, dq) for constant parameters a (eq. 22)."""
    rng = np.random.default_rng(100)
    n = 200
    q, dq, du, ddu = _random_inputs(rng, n)
    a = rng.uniform(0.05, 3.0, (n, 5))
    w = law.regressor(q, dq, du, ddu, p)
    assert w.shape == (n, 2, 5)
    expected = (np.einsum("kij,kj->ki", paper_arm.inertia_from_parameters(a, q), ddu)
                + np.einsum("kij,kj->ki",
                            paper_arm.coriolis_from_parameters(a, np.zeros((n, 3)), q, dq), du)
                + paper_arm.drag_from_parameters(a[:, 3:], q, dq, np.zeros((n, 2, 3)), arm))
    # Terms reach 54 N m; measured difference 2.1e-14 (a handful of float operations).
    # C with dq in place of u_r', or h12 = a2 + 2 a3 cos q2, misses by O(1).
    assert_allclose(np.einsum("kij,kj->ki", w, a), expected, rtol=0, atol=1e-12)


def test_nominal_estimates() -> None:
    """a^(0) is the dry nominal model: (2.189, 0.267, 0.5, 0, 0), exactly as printed."""
    expected = (2.189, 0.267, 0.5, 0.0, 0.0)
    assert_allclose(law.nominal_estimates(paper_arm.PAPER_ARM), expected, rtol=0, atol=1e-12)
    assert_allclose(PAPER.a_hat0, expected, rtol=0, atol=1e-12)


def test_desired_trajectory_and_its_derivatives() -> None:
    """qd = (pi/6, pi/4)(1 - cos pi t); dqd and ddqd are its derivatives (central differences)."""
    t = np.linspace(0.0, 3.0, 61)
    qd, dqd, ddqd = law.desired_trajectory(t)
    assert qd.shape == (61, 2)
    amp = np.array([math.pi / 6.0, math.pi / 4.0])
    assert_allclose(qd, amp * (1.0 - np.cos(math.pi * t))[:, None], rtol=0, atol=1e-15)
    assert_allclose(law.desired_trajectory(1.0)[0], 2.0 * amp, rtol=1e-15)
    h = 1e-5
    plus, minus = law.desired_trajectory(t + h), law.desired_trajectory(t - h)
    # Measured error 1.3e-9 (truncation h^2/6 |qd''''| plus roundoff); a sign or factor-pi slip
    # is O(1).
    assert_allclose(dqd, (plus[0] - minus[0]) / (2.0 * h), rtol=0, atol=1e-8)
    assert_allclose(ddqd, (plus[1] - minus[1]) / (2.0 * h), rtol=0, atol=1e-8)


def test_reference_velocities() -> None:
    """s = de + K e = dq - u_r', and u_r'' is the time derivative of u_r' along the motion."""
    rng = np.random.default_rng(101)
    q0, dq0 = rng.uniform(-1.0, 1.0, 2), rng.uniform(-2.0, 2.0, 2)
    acc = rng.uniform(-5.0, 5.0, 2)
    t0 = float(rng.uniform(0.2, 2.8))
    du, ddu, s = law.reference_velocities(t0, q0, dq0, PAPER)
    qd, dqd, _ = law.desired_trajectory(t0)
    e, de = q0 - qd, dq0 - dqd
    assert_allclose(s, de + np.asarray(PAPER.K) * e, rtol=0, atol=1e-14)
    assert_allclose(s, dq0 - du, rtol=0, atol=1e-14)
    h = 1e-5

    def du_at(t: float) -> np.ndarray:
        tau = t - t0
        return law.reference_velocities(t, q0 + dq0 * tau + 0.5 * acc * tau**2,
                                        dq0 + acc * tau, PAPER)[0]

    # u_r'' = ddqd - K de does not depend on ddq; u_r' along q(t) has derivative
    # ddqd - K de too. Measured difference error 4.3e-9; a wrong K term errs by O(10).
    assert_allclose(ddu, (du_at(t0 + h) - du_at(t0 - h)) / (2.0 * h), rtol=0, atol=1e-7)


def _controls(mode: str, seed: int, n: int = 100) -> tuple[np.ndarray, ...]:
    """tau, da^/dt and the inputs for random states and positive random estimates."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(0.0, 3.0, n)
    q, dq = rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(-2.0, 2.0, (n, 2))
    a_hat = rng.uniform(0.05, 3.0, (n, 5))
    tau, da = law.control(t, q, dq, a_hat, law.ControllerParams(mode=mode))
    return tau, da, t, q, dq, a_hat


def _model_terms(t: np.ndarray, q: np.ndarray, dq: np.ndarray,
                 a_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """W a^ - K_D s, -Gamma W^T s and s, computed from the regressor."""
    du, ddu, s = law.reference_velocities(t, q, dq, PAPER)
    w = law.regressor(q, dq, du, ddu, PAPER)
    tau_bar = np.einsum("kij,kj->ki", w, a_hat) - np.asarray(PAPER.K_D) * s
    da = -np.asarray(PAPER.Gamma) * np.einsum("kji,kj->ki", w, s)
    return tau_bar, da, s


def test_baseline_has_no_adaptation_and_no_robust_term() -> None:
    """mode='baseline': da^/dt = 0 and tau = W a^ - K_D s."""
    tau, da, t, q, dq, a_hat = _controls("baseline", 102)
    tau_bar, _, _ = _model_terms(t, q, dq, a_hat)
    assert_allclose(da, 0.0, rtol=0, atol=0)
    # The robust term on these states has norm 0.08 to 4.4 N m; 1e-12 excludes it.
    assert_allclose(tau, tau_bar, rtol=0, atol=1e-12)


def test_adaptive_law_without_robust_term() -> None:
    """mode='adaptive': tau = W a^ - K_D s and da^/dt = -Gamma W^T s (eq. 23)."""
    tau, da, t, q, dq, a_hat = _controls("adaptive", 103)
    tau_bar, da_expected, _ = _model_terms(t, q, dq, a_hat)
    assert_allclose(tau, tau_bar, rtol=0, atol=1e-12)
    # da^/dt reaches 640 (Gamma_4 = 120); measured difference 5.7e-14.
    assert_allclose(da, da_expected, rtol=0, atol=1e-10)


def _rho(q: np.ndarray, dq: np.ndarray, b_hat: np.ndarray, p: law.ControllerParams) -> np.ndarray:
    """rho of MODEL.md 5, written out: ||(Lc1 g1 + |L1 c2 + Lc2| g2, Lc2 g2)||."""
    v_f = p.fluid_speed_bound
    lever = p.L1 * np.cos(q[:, 1]) + p.Lc2
    v = np.stack((p.Lc1 * dq[:, 0], lever * dq[:, 0] + p.Lc2 * dq[:, 1]), -1)
    g = np.maximum(b_hat, 0.0) * (2.0 * np.abs(v) * v_f + v_f**2)
    return np.hypot(p.Lc1 * g[:, 0] + np.abs(lever) * g[:, 1], p.Lc2 * g[:, 1])


def test_robust_term_magnitude_and_direction() -> None:
    """R = tau(adaptive_robust) - tau(adaptive) has norm rho ||s|| / (||s|| + eps), opposite s."""
    tau_r, da_r, t, q, dq, a_hat = _controls("adaptive_robust", 104)
    tau_a, da_a, *_ = _controls("adaptive", 104)
    _, _, s = _model_terms(t, q, dq, a_hat)
    r = tau_r - tau_a
    norm_s = np.linalg.norm(s, axis=-1)
    rho = _rho(q, dq, a_hat[:, 3:], PAPER)
    assert np.all(rho > 0.0)
    assert_allclose(np.linalg.norm(r, axis=-1), rho * norm_s / (norm_s + PAPER.eps), rtol=1e-12)
    cosine = np.sum(r * s, -1) / (np.linalg.norm(r, axis=-1) * norm_s)
    assert_allclose(cosine, -1.0, rtol=1e-12)
    # Exact: the robust term does not touch adaptation; da^/dt is the same code on the
    # same inputs in both modes.
    assert_allclose(da_r, da_a, rtol=0, atol=0)


def test_robust_gain_uses_clipped_drag_estimates() -> None:
    """Negative b^ estimates count as zero in rho (g_i = max(b^_i, 0) ...)."""
    rng = np.random.default_rng(105)
    q, dq = rng.uniform(-1.5, 1.5, (20, 2)), rng.uniform(-2.0, 2.0, (20, 2))
    s = rng.uniform(-1.0, 1.0, (20, 2))
    a_neg = np.tile([2.0, 0.3, 0.5, -1.0, -0.3], (20, 1))
    assert_allclose(law.robust_term(q, dq, s, a_neg, PAPER), 0.0, rtol=0, atol=0)
    a_pos = np.tile([2.0, 0.3, 0.5, 1.17, 0.34], (20, 1))
    r = law.robust_term(q, dq, s, a_pos, PAPER)
    norm_s = np.linalg.norm(s, axis=-1)
    expected = _rho(q, dq, a_pos[:, 3:], PAPER) * norm_s / (norm_s + PAPER.eps)
    assert_allclose(np.linalg.norm(r, axis=-1), expected, rtol=1e-12)


def test_default_fluid_speed_bound() -> None:
    """V_f = |u_c| + u_wa = 0.5 + 0.1074 m/s for the paper case."""
    assert_allclose(PAPER.fluid_speed_bound, 0.6074, rtol=0, atol=5e-5)


def test_rho_bounds_the_fluid_drag() -> None:
    """With b^ = b, ||D(q, dq, u) - D(q, dq, 0)|| <= rho whenever each |u_i| <= V_f."""
    rng = np.random.default_rng(106)
    n = 2000
    arm = paper_arm.ArmParams(configuration_dependent=False)  # b2 constant, as the estimate
    q, dq = rng.uniform(-math.pi, math.pi, (n, 2)), rng.uniform(-2.0, 2.0, (n, 2))
    dq[: n // 4] = 0.0  # at rest the fluid's drag is b u^2: needs the V_f^2 term
    direction = rng.normal(size=(n, 2, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    fluid = direction * PAPER.fluid_speed_bound * rng.uniform(0.0, 1.0, (n, 2, 1)) ** 0.3
    d_wc = paper_arm.drag(q, dq, fluid, arm) - paper_arm.drag(q, dq, np.zeros((n, 2, 3)), arm)
    rho = _rho(q, dq, np.tile([arm.b1, arm.b2], (n, 1)), PAPER)
    ratio = np.linalg.norm(d_wc, axis=-1) / rho
    assert np.max(ratio) <= 1.0 + 1e-12
    assert np.max(ratio) > 0.5  # and the bound is not vacuous (measured max 0.84)


@pytest.mark.parametrize("mode", law.MODES)
def test_step_is_forward_euler(mode: str) -> None:
    """law.step returns tau_k and a^_{k+1} = a^_k + dt da^/dt."""
    rng = np.random.default_rng(107)
    a_hat = rng.uniform(0.05, 3.0, 5)
    q, dq = rng.uniform(-1.0, 1.0, 2), rng.uniform(-1.0, 1.0, 2)
    p = law.ControllerParams(mode=mode)
    tau, da = law.control(0.7, q, dq, a_hat, p)
    tau_k, a_next = law.step(a_hat, 0.7, q, dq, 1e-3, p)
    assert_allclose(tau_k, tau, rtol=0, atol=0)  # law.step returns control's tau itself
    assert_allclose(a_next, a_hat + 1e-3 * da, rtol=0, atol=1e-15)


def test_control_broadcasts_over_batches() -> None:
    """control on (B, 2) states equals B single calls."""
    tau, da, t, q, dq, a_hat = _controls("adaptive_robust", 108, n=5)
    for i in range(5):
        tau_i, da_i = law.control(t[i], q[i], dq[i], a_hat[i], PAPER)
        assert_allclose(tau[i], tau_i, rtol=0, atol=1e-12)
        assert_allclose(da[i], da_i, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kwargs", [{"mode": "robust"}, {"K": (10.0, -1.0)}, {"eps": 0.0},
                                    {"Gamma": (1.0, 1.0, 1.0, 1.0)},
                                    {"fluid_speed_bound": -0.1}])
def test_invalid_controller_raises(kwargs: dict[str, object]) -> None:
    """Bad modes and non-positive gains are refused at construction."""
    with pytest.raises(ValueError):
        law.ControllerParams(**kwargs)  # type: ignore[arg-type]


def test_lyapunov_function_decreases_in_still_water() -> None:
    """V = 1/2 s^T H s + 1/2 a~^T Gamma^-1 a~ never rises (eq. 19-24): the matched case.

    Still water, constant-parameter plant (the regressor is then exact), mode 'adaptive'
    (no robust term), paper gains, 3 s. In continuous time dV/dt = -s^T K_D s.
    """
    sc = Scenario(
        ocean=ocean.OceanParams(current=(0.0, 0.0, 0.0), wave_amplitude=0.0),
        arm=paper_arm.ArmParams(configuration_dependent=False),
        run=RunParams(steps=3000),
        controller=law.ControllerParams(mode="adaptive"),
    )
    out = closed_loop.simulate(sc)
    _, _, s = law.reference_velocities(out["t"], out["q"], out["dq"], sc.controller)
    a_err = out["a_hat"] - out["actual"]
    h = paper_arm.inertia(out["q"], sc.arm)
    v = (0.5 * np.einsum("ki,kij,kj->k", s, h, s)
         + 0.5 * np.sum(a_err**2 / np.asarray(sc.controller.Gamma), -1))
    dissipated = sc.run.dt * np.einsum("ki,i,ki->k", s, np.asarray(sc.controller.K_D), s)
    # Discrete time: tau is held over each RK4 step while the ideal law moves, and a^ is
    # forward-Euler; both add O(dt^2) per step. Measured: V rises only over the first six
    # steps (s starts at 0, so there is nothing to dissipate yet), by at most 6.6e-6 =
    # 1.1e-5 V_0 (1.6e-6 at dt = 0.5 ms: the dt^2 scaling). A sign error in the adaptive law
    # or a non-skew C raises V by O(dt) per step.
    tol = 2e-5 * v[0]
    assert np.max(np.diff(v)) <= tol
    assert v[-1] < 0.5 * v[0]  # measured V_end / V_0 = 0.30
    # The energy balance: V_0 - V_end = sum dt s^T K_D s, up to the O(dt) discretisation
    # (measured relative gap 4.1e-3 at dt = 1 ms, 2.1e-3 at 0.5 ms).
    assert_allclose(v[0] - v[-1], np.sum(dissipated[:-1]), rtol=1e-2)
