"""The paper arm's closed-loop step for a batch of arms, compiled (MODEL.md 6).

numba, as :mod:`uw_arm_sim.model.kernels`. The readable reference of each equation is
numpy: the plant in :mod:`uw_arm_sim.model.paper_arm` (section 4, eq. 32, 33), the waves
in ``uw_ocean_env.ocean`` (eq. 9), the law in ``uw_arm_controller.law`` (eq. 14, 22, 23,
28, 34); this kernel restates them on scalars, one arm at a time in one loop, in the
reference's order of operations. Over a batch the numpy code makes hundreds of passes over
arrays of the batch size per step, each with its temporaries; the kernel makes one.
test/test_paper_kernels.py holds the two equal (1e-12). :func:`step` is one arm's RK4 step
for the plant node: paper_arm.step's bits under OpenBLAS's AVX-512 kernels, within the
rounding of its 2x2 solve under others (test/test_paper_one_arm.py).

Each arm's parameters are one row of three tables (columns below), built once per run by
``uw_arm_sim.experiment.closed_loop``: the arm, the controller, the sea.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from llvmlite import ir  # numba's code generator, for fma below
from numba import types
from numba.extending import intrinsic
from numpy.typing import ArrayLike, NDArray

from uw_arm_sim.model.jit import arg, jit

#: columns of the arm table: ArmParams' floats, then the base (bx, by, bz)
ARM_COLUMNS = ("m1", "m2", "I1", "I2", "L1", "Lc1", "Lc2", "m_ad1", "m_ad2", "I_ad1",
               "I_ad2", "b1", "b2", "bx", "by", "bz")
M1, M2, I1, I2, L1, LC1, LC2, M_AD1, M_AD2, I_AD1, I_AD2, B1, B2, BX, BY, BZ = range(16)
#: columns of the controller table: diag K, diag K_D, diag Gamma, then its floats
CONTROLLER_COLUMNS = ("K1", "K2", "K_D1", "K_D2", "Gamma1", "Gamma2", "Gamma3", "Gamma4",
                      "Gamma5", "eps", "fluid_speed_bound", "L1", "Lc1", "Lc2")
K1, K2, KD1, KD2, G1, G2, G3, G4, G5, EPS, V_F, C_L1, C_LC1, C_LC2 = range(14)
#: columns of the sea table (eq. 9): k, omega, cos and sin of the heading, and the
#: orbital amplitudes xi_a omega / sinh(k h) times cosh and sinh of k (z + h) at the
#: arm's height z = bz (the links move in the plane of the base, MODEL.md 1)
SEA_COLUMNS = ("k", "omega", "cos_heading", "sin_heading", "horizontal", "vertical")
K_W, OMEGA, COS_H, SIN_H, HORIZONTAL, VERTICAL = range(6)
#: the modes of uw_arm_controller.law.MODES, by index
ADAPTIVE_ROBUST, ADAPTIVE, BASELINE = range(3)


@jit
def _forces(c1: float, s1: float, c2: float, s2: float, dq1: float, dq2: float,
            tau1: float, tau2: float, ux1: float, uy1: float, ux2: float, uy2: float,
            arm: Any, b: int, configuration_dependent: bool,
            squares: tuple[float, float, float]) -> tuple[float, float, float, float, float]:
    """(h11, h12, h22) of H* (eq. 33) and tau - C* dq - D (eq. 32) at (cos, sin of q1, q2),
    dq; ``squares`` = (L1^2, Lc1^2, Lc2^2)."""
    # the true parameters at q (section 5) and their q2-derivatives
    if configuration_dependent:
        m2s, i2s = arm[b, M2] + arm[b, M_AD2] * c2, arm[b, I2] + arm[b, I_AD2] * c2
        dm2s, di2s = -arm[b, M_AD2] * s2, -arm[b, I_AD2] * s2
        b2 = arm[b, B2] * abs(c2)
    else:
        m2s, i2s = arm[b, M2] + arm[b, M_AD2], arm[b, I2] + arm[b, I_AD2]
        dm2s = di2s = 0.0
        b2 = arm[b, B2]
    m1s, i1s = arm[b, M1] + arm[b, M_AD1], arm[b, I1] + arm[b, I_AD1]
    la, lc1, lc2 = arm[b, L1], arm[b, LC1], arm[b, LC2]
    arm2, lc2_2, l1_lc2 = squares[0] + squares[2], squares[2], la * lc2
    a1 = m2s * arm2 + (m1s * squares[1] + i1s) + i2s
    a2 = m2s * lc2_2 + i2s
    a3 = m2s * l1_lc2
    da1, da2, da3 = dm2s * arm2 + di2s, dm2s * lc2_2 + di2s, dm2s * l1_lc2
    # C* dq from the Christoffel symbols of H* (MODEL.md 4)
    da3_c2, a3_s2 = da3 * c2, a3 * s2
    half_dh11 = 0.5 * (da1 + 2.0 * (da3_c2 - a3_s2))
    dh12 = da2 + da3_c2 - a3_s2
    half_dh11_dq1 = half_dh11 * dq1
    c_dq1 = half_dh11 * dq2 * dq1 + (half_dh11_dq1 + dh12 * dq2) * dq2
    c_dq2 = -half_dh11_dq1 * dq1 + 0.5 * da2 * dq2 * dq2
    # D = sum_i J_in^T b_i v_i |v_i|, v_i = n_i . (dp_i/dt - u_i) (eq. 10-12)
    c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
    lever = la * c2 + lc2
    v1 = lc1 * dq1 - (-s1 * ux1 + c1 * uy1)
    v2 = (lever * dq1 + lc2 * dq2) - (-s12 * ux2 + c12 * uy2)
    f1, f2 = arm[b, B1] * v1 * abs(v1), b2 * v2 * abs(v2)
    d1, d2 = lc1 * f1 + lever * f2, lc2 * f2
    a3_c2 = a3 * c2
    return a1 + 2.0 * a3_c2, a2 + a3_c2, a2, tau1 - c_dq1 - d1, tau2 - c_dq2 - d2


def _fma_typing(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """a b + c rounded once (LLVM's fma), as OpenBLAS's kernels compute an axpy."""
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        double = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [double],
                                              ir.FunctionType(double, [double] * 3))
        return builder.call(fn, args)
    return types.float64(types.float64, types.float64, types.float64), codegen


_fma: Any = intrinsic(_fma_typing)


@jit
def _solve_as_dgesv(h11: float, h12: float, h21: float, h22: float, r1: float,
                    r2: float) -> tuple[float, float]:
    """x solving H x = r as np.linalg.solve does for one 2x2 system under OpenBLAS's AVX-512
    kernels, to the bit: dgesv (dgetf2: partial pivoting, the column scaled by the pivot's
    reciprocal; dgetrs: two trsv, their axpy fused multiply-adds, divisions by the
    diagonal)."""
    if abs(h21) > abs(h11):  # idamax: the first of equal magnitudes
        h11, h12, h21, h22, r1, r2 = h21, h22, h11, h12, r2, r1
    l21 = h21 * (1.0 / h11)
    x2 = _fma(-l21, r1, r2) / (h22 - l21 * h12)
    return _fma(-x2, h12, r1) / h11, x2


@jit
def _ddq(q1: float, q2: float, dq1: float, dq2: float, tau1: float, tau2: float,
         ux1: float, uy1: float, ux2: float, uy2: float, arm: Any, b: int,
         configuration_dependent: bool, squares: tuple[float, float, float],
         as_dgesv: bool) -> tuple[float, float]:
    """ddq solving H* ddq = tau - C* dq - D (eq. 32, 33): as np.linalg.solve does for one
    arm (``as_dgesv``), else by elimination as paper_arm._solve_2x2 does for a batch."""
    h11, h12, h22, r1, r2 = _forces(math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2),
                                    dq1, dq2, tau1, tau2, ux1, uy1, ux2, uy2, arm, b,
                                    configuration_dependent, squares)
    if as_dgesv:
        return _solve_as_dgesv(h11, h12, h12, h22, r1, r2)
    l21 = h12 / h11
    ddq2 = (r2 - l21 * r1) / (h22 - l21 * h12)
    return (r1 - h12 * ddq2) / h11, ddq2


@jit
def _rk4(q1: float, q2: float, dq1: float, dq2: float, tau1: float, tau2: float,
         ux: tuple[float, float], uy: tuple[float, float], dt: float, arm: Any, b: int,
         configuration_dependent: bool, squares: tuple[float, float, float],
         as_dgesv: bool) -> tuple[float, float, float, float]:
    """x_{k+1} of arm b by one classical RK4 step, tau and the water held (paper_arm.step,
    in its order of operations)."""
    args = (arm, b, configuration_dependent, squares, as_dgesv)
    k1d1, k1d2 = _ddq(q1, q2, dq1, dq2, tau1, tau2, ux[0], uy[0], ux[1], uy[1], *args)
    h = 0.5 * dt
    y1, y2, y3, y4 = q1 + h * dq1, q2 + h * dq2, dq1 + h * k1d1, dq2 + h * k1d2
    k2q1, k2q2 = y3, y4
    k2d1, k2d2 = _ddq(y1, y2, y3, y4, tau1, tau2, ux[0], uy[0], ux[1], uy[1], *args)
    y1, y2, y3, y4 = q1 + h * k2q1, q2 + h * k2q2, dq1 + h * k2d1, dq2 + h * k2d2
    k3q1, k3q2 = y3, y4
    k3d1, k3d2 = _ddq(y1, y2, y3, y4, tau1, tau2, ux[0], uy[0], ux[1], uy[1], *args)
    y1, y2, y3, y4 = q1 + dt * k3q1, q2 + dt * k3q2, dq1 + dt * k3d1, dq2 + dt * k3d2
    k4q1, k4q2 = y3, y4
    k4d1, k4d2 = _ddq(y1, y2, y3, y4, tau1, tau2, ux[0], uy[0], ux[1], uy[1], *args)
    sixth = dt / 6.0
    return (q1 + sixth * (dq1 + 2.0 * k2q1 + 2.0 * k3q1 + k4q1),
            q2 + sixth * (dq2 + 2.0 * k2q2 + 2.0 * k3q2 + k4q2),
            dq1 + sixth * (k1d1 + 2.0 * k2d1 + 2.0 * k3d1 + k4d1),
            dq2 + sixth * (k1d2 + 2.0 * k2d2 + 2.0 * k3d2 + k4d2))


@jit
def step_one(x: Any, tau: Any, u_fluid: Any, dt: float, arm: Any, squares: Any,
             configuration_dependent: bool, out: Any) -> None:
    """One classical RK4 step of one arm, as paper_arm.step (:func:`step`): x, out (4,), tau (2,),
    u_fluid (2, 3), arm one row (1, 16) of ARM_COLUMNS, squares (L1^2, Lc1^2, Lc2^2) as
    Python computes them (its pow is not always x * x)."""
    out[0], out[1], out[2], out[3] = _rk4(
        x[0], x[1], x[2], x[3], tau[0], tau[1], (u_fluid[0, 0], u_fluid[1, 0]),
        (u_fluid[0, 1], u_fluid[1, 1]), dt, arm, 0, configuration_dependent,
        (squares[0], squares[1], squares[2]), True)


class OneArm(NamedTuple):
    """One arm's parameters as step_one takes them (:func:`one_arm`)."""

    arm: NDArray[np.float64]
    squares: NDArray[np.float64]
    configuration_dependent: bool


def one_arm(arm: Any) -> OneArm | None:
    """``arm`` (paper_arm.ArmParams) for :func:`step`; None for a batch of arms."""
    values = [getattr(arm, name) for name in ARM_COLUMNS[:-3]]
    base = np.asarray(arm.base, dtype=np.float64)
    if base.shape != (3,) or any(np.ndim(v) for v in values):
        return None
    row = np.array([values + base.tolist()], dtype=np.float64)
    # the same expressions as paper_arm._parameter_parts, on the same types
    squares = np.array([arm.L1**2, arm.Lc1**2, arm.Lc2**2], dtype=np.float64)
    return OneArm(row, squares, bool(arm.configuration_dependent))


def step(x: ArrayLike, tau: ArrayLike, u_fluid: ArrayLike, dt: float,
         one: OneArm) -> NDArray[np.float64]:
    """paper_arm.step of one arm, compiled: x (4,), tau (2,), u_fluid (2, 3). Its bits do not
    depend on the BLAS; numpy's do (the same under OpenBLAS's AVX-512 kernels)."""
    xa, ta, ua = arg(x), arg(tau), arg(u_fluid)
    if xa.shape != (4,) or ta.shape != (2,) or ua.shape != (2, 3):
        raise ValueError(f"one arm: x (4,), tau (2,), u_fluid (2, 3), got {xa.shape}, "
                         f"{ta.shape}, {ua.shape}")
    out = np.empty(4)
    step_one(xa, ta, ua, float(dt), one.arm, one.squares, one.configuration_dependent, out)
    return out


@jit
def closed_loop_step(t: float, dt: float, advance: bool, desired: Any, x: Any, a_hat: Any,
                     current: Any, arm: Any, ctrl: Any, sea: Any, mode: int,
                     configuration_dependent: bool, out_points: Any, out_current: Any,
                     out_wave: Any, out_tau: Any, out_a_hat: Any, out_x: Any) -> None:
    """Step k of MODEL.md 6 for B arms: the centroids, the water there, tau_k and a^_{k+1}
    (and x_{k+1} by one RK4 step if ``advance``).

    desired = (qd1, qd2, dqd1, dqd2, ddqd1, ddqd2) at t; x (B, 4), a_hat (B, 5), the
    uniform current (B, 3); out_points, out_current, out_wave (B, 2, 3), out_tau (B, 2).
    """
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = (desired[0], desired[1], desired[2], desired[3],
                                          desired[4], desired[5])
    for b in range(x.shape[0]):
        q1, q2, dq1, dq2 = x[b, 0], x[b, 1], x[b, 2], x[b, 3]
        c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
        c12, s12 = c1 * c2 - s1 * s2, s1 * c2 + c1 * s2
        # the centroids (MODEL.md 1) and the water there (eq. 9)
        la, lc1, lc2 = arm[b, L1], arm[b, LC1], arm[b, LC2]
        bx, by, bz = arm[b, BX], arm[b, BY], arm[b, BZ]
        px = (bx + lc1 * c1, bx + (la * c1 + lc2 * c12))
        py = (by + lc1 * s1, by + (la * s1 + lc2 * s12))
        for i in range(2):
            out_points[b, i, 0], out_points[b, i, 1], out_points[b, i, 2] = px[i], py[i], bz
            for j in range(3):
                out_current[b, i, j] = current[b, j]
            phase = sea[b, K_W] * (px[i] * sea[b, COS_H] + py[i] * sea[b, SIN_H]) \
                - sea[b, OMEGA] * t
            u = sea[b, HORIZONTAL] * math.cos(phase)
            out_wave[b, i, 0], out_wave[b, i, 1] = u * sea[b, COS_H], u * sea[b, SIN_H]
            out_wave[b, i, 2] = sea[b, VERTICAL] * math.sin(phase)
        ux = (current[b, 0] + out_wave[b, 0, 0], current[b, 0] + out_wave[b, 1, 0])
        uy = (current[b, 1] + out_wave[b, 0, 1], current[b, 1] + out_wave[b, 1, 1])
        # u_r', u_r'', s (eq. 14)
        du1 = dqd1 - ctrl[b, K1] * (q1 - qd1)
        du2 = dqd2 - ctrl[b, K2] * (q2 - qd2)
        ddu1 = ddqd1 - ctrl[b, K1] * (dq1 - dqd1)
        ddu2 = ddqd2 - ctrl[b, K2] * (dq2 - dqd2)
        s_1, s_2 = dq1 - du1, dq2 - du2
        # W (eq. 22; MODEL.md 5) and tau = W a^ - K_D s (eq. 34)
        lever = ctrl[b, C_L1] * c2 + ctrl[b, C_LC2]
        v1, v2 = ctrl[b, C_LC1] * dq1, lever * dq1 + ctrl[b, C_LC2] * dq2
        drag1, drag2 = v1 * abs(v1), v2 * abs(v2)
        w13 = c2 * (2.0 * ddu1 + ddu2) - s2 * (dq2 * du1 + (dq1 + dq2) * du2)
        w14, w15 = ctrl[b, C_LC1] * drag1, lever * drag2
        w22, w23, w25 = ddu1 + ddu2, c2 * ddu1 + s2 * dq1 * du1, ctrl[b, C_LC2] * drag2
        a = a_hat[b]
        tau1 = ddu1 * a[0] + ddu2 * a[1] + w13 * a[2] + w14 * a[3] + w15 * a[4] \
            - ctrl[b, KD1] * s_1
        tau2 = w22 * a[1] + w23 * a[2] + w25 * a[4] - ctrl[b, KD2] * s_2
        if mode == ADAPTIVE_ROBUST:  # R = -s / (||s|| + eps) rho (eq. 25, 28)
            v_f = ctrl[b, V_F]
            g1 = (0.0 if a[3] < 0.0 else a[3]) * (2.0 * abs(v1) * v_f + v_f**2)
            g2 = (0.0 if a[4] < 0.0 else a[4]) * (2.0 * abs(v2) * v_f + v_f**2)
            rho = math.hypot(ctrl[b, C_LC1] * g1 + abs(lever) * g2, ctrl[b, C_LC2] * g2)
            gain = rho / (math.sqrt(s_1 * s_1 + s_2 * s_2) + ctrl[b, EPS])
            tau1, tau2 = tau1 + -s_1 * gain, tau2 + -s_2 * gain
        out_tau[b, 0], out_tau[b, 1] = tau1, tau2
        if mode == BASELINE:  # a^ frozen
            for j in range(5):
                out_a_hat[b, j] = a[j] + 0.0
        else:  # a^_{k+1} = a^_k - dt Gamma W^T s (eq. 23; MODEL.md 6)
            out_a_hat[b, 0] = a[0] + dt * (-ctrl[b, G1] * (ddu1 * s_1))
            out_a_hat[b, 1] = a[1] + dt * (-ctrl[b, G2] * (ddu2 * s_1 + w22 * s_2))
            out_a_hat[b, 2] = a[2] + dt * (-ctrl[b, G3] * (w13 * s_1 + w23 * s_2))
            out_a_hat[b, 3] = a[3] + dt * (-ctrl[b, G4] * (w14 * s_1))
            out_a_hat[b, 4] = a[4] + dt * (-ctrl[b, G5] * (w15 * s_1 + w25 * s_2))
        if not advance:
            continue
        out_x[b, 0], out_x[b, 1], out_x[b, 2], out_x[b, 3] = _rk4(
            q1, q2, dq1, dq2, tau1, tau2, ux, uy, dt, arm, b, configuration_dependent,
            (la**2, lc1**2, lc2**2), False)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels as closed_loop and the plant call
    them (closed_loop_step, step_one), on one arm."""
    step_one(np.zeros(4), np.zeros(2), np.zeros((2, 3)), 1e-3, np.ones((1, len(ARM_COLUMNS))),
             np.ones(3), True, np.empty(4))
    closed_loop_step(0.0, 1e-3, True, np.zeros(6), np.zeros((1, 4)), np.zeros((1, 5)),
                     np.zeros((1, 3)), np.ones((1, len(ARM_COLUMNS))),
                     np.ones((1, len(CONTROLLER_COLUMNS))),
                     np.ones((1, len(SEA_COLUMNS))), ADAPTIVE_ROBUST, True,
                     np.empty((1, 2, 3)), np.empty((1, 2, 3)), np.empty((1, 2, 3)),
                     np.empty((1, 2)), np.empty((1, 5)), np.empty((1, 4)))
