"""Benchmark: the one-process paper case (3,001 steps, one arm), steps per second.

The core (uw_arm_sim.experiment.closed_loop, numpy) against a straightforward pure-Python
implementation of the same step (math module, lists) written out below. The two
are first checked to agree to 1e-9 over the whole run, then each is timed in
alternation, REPEATS times; the medians and their ratio are printed.

    .venv/bin/python benchmarks/closed_loop.py [--repeats 5]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uw_arm_controller import law  # noqa: E402
from uw_arm_sim.experiment import closed_loop  # noqa: E402
from uw_arm_sim.experiment.scenario import Scenario  # noqa: E402
from uw_ocean_env import ocean  # noqa: E402

# -- the same model in pure Python (MODEL.md 3-6, paper case constants) -----------------

SC = Scenario()
ARM, CTRL, SEA = SC.arm, SC.controller, SC.ocean
K_W = 2.0 * math.pi / SEA.wave_length
OMEGA = math.sqrt(SEA.g * SEA.wave_length / (2.0 * math.pi)) * K_W  # deep rule (MODEL.md 3)
WAVE_SCALE = SEA.wave_amplitude * OMEGA / math.sinh(K_W * SEA.depth)
V_F = CTRL.fluid_speed_bound


def py_centroids(q1: float, q2: float) -> list[list[float]]:
    bx, by, bz = ARM.base
    c1, s1, c12, s12 = math.cos(q1), math.sin(q1), math.cos(q1 + q2), math.sin(q1 + q2)
    return [[bx + ARM.Lc1 * c1, by + ARM.Lc1 * s1, bz],
            [bx + ARM.L1 * c1 + ARM.Lc2 * c12, by + ARM.L1 * s1 + ARM.Lc2 * s12, bz]]


def py_fluid(points: list[list[float]], t: float) -> list[list[float]]:
    out = []
    for x, _, z in points:  # heading 0: waves along +x
        phase = K_W * x - OMEGA * t
        above = K_W * (z + SEA.depth)
        u = WAVE_SCALE * math.cosh(above) * math.cos(phase)
        w = WAVE_SCALE * math.sinh(above) * math.sin(phase)
        out.append([SEA.current[0] + u, SEA.current[1], SEA.current[2] + w])
    return out


def py_control(t: float, q: list[float], dq: list[float],
               a: list[float]) -> tuple[list[float], list[float]]:
    amp = (math.pi / 6.0, math.pi / 4.0)
    w = math.pi
    qd = [amp[i] * (1.0 - math.cos(w * t)) for i in range(2)]
    dqd = [amp[i] * w * math.sin(w * t) for i in range(2)]
    ddqd = [amp[i] * w * w * math.cos(w * t) for i in range(2)]
    du = [dqd[i] - CTRL.K[i] * (q[i] - qd[i]) for i in range(2)]
    ddu = [ddqd[i] - CTRL.K[i] * (dq[i] - dqd[i]) for i in range(2)]
    s = [dq[i] - du[i] for i in range(2)]
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    lever = CTRL.L1 * c2 + CTRL.Lc2
    v1, v2 = CTRL.Lc1 * dq[0], lever * dq[0] + CTRL.Lc2 * dq[1]
    w_rows = [
        [ddu[0], ddu[1],
         c2 * (2.0 * ddu[0] + ddu[1]) - s2 * (dq[1] * du[0] + (dq[0] + dq[1]) * du[1]),
         CTRL.Lc1 * v1 * abs(v1), lever * v2 * abs(v2)],
        [0.0, ddu[0] + ddu[1], c2 * ddu[0] + s2 * dq[0] * du[0], 0.0, CTRL.Lc2 * v2 * abs(v2)],
    ]
    tau = [sum(w_rows[i][j] * a[j] for j in range(5)) - CTRL.K_D[i] * s[i] for i in range(2)]
    if CTRL.mode == "adaptive_robust":
        g = [max(a[3 + i], 0.0) * (2.0 * abs(v) * V_F + V_F * V_F) for i, v in enumerate((v1, v2))]
        rho = math.hypot(CTRL.Lc1 * g[0] + abs(lever) * g[1], CTRL.Lc2 * g[1])
        gain = rho / (math.hypot(s[0], s[1]) + CTRL.eps)
        tau = [tau[i] - s[i] * gain for i in range(2)]
    da = [-CTRL.Gamma[j] * (w_rows[0][j] * s[0] + w_rows[1][j] * s[1]) for j in range(5)]
    return tau, da


def py_derivative(x: list[float], tau: list[float], u: list[list[float]]) -> list[float]:
    q1, q2, dq1, dq2 = x
    c2, s2 = math.cos(q2), math.sin(q2)
    m2s, i2s = ARM.m2 + ARM.m_ad2 * c2, ARM.I2 + ARM.I_ad2 * c2
    dm2s, di2s = -ARM.m_ad2 * s2, -ARM.I_ad2 * s2
    l2 = ARM.L1**2 + ARM.Lc2**2
    a1 = (ARM.m1 + ARM.m_ad1) * ARM.Lc1**2 + m2s * l2 + ARM.I1 + ARM.I_ad1 + i2s
    a2 = m2s * ARM.Lc2**2 + i2s
    a3 = m2s * ARM.L1 * ARM.Lc2
    da1, da2, da3 = dm2s * l2 + di2s, dm2s * ARM.Lc2**2 + di2s, dm2s * ARM.L1 * ARM.Lc2
    b1, b2 = ARM.b1, ARM.b2 * abs(c2)
    h11, h12, h22 = a1 + 2.0 * a3 * c2, a2 + a3 * c2, a2
    dh11 = da1 + 2.0 * (da3 * c2 - a3 * s2)
    dh12 = da2 + da3 * c2 - a3 * s2
    cdq1 = 0.5 * dh11 * dq2 * dq1 + (0.5 * dh11 * dq1 + dh12 * dq2) * dq2
    cdq2 = -0.5 * dh11 * dq1 * dq1 + 0.5 * da2 * dq2 * dq2
    t1, t12 = q1, q1 + q2
    un1 = -math.sin(t1) * u[0][0] + math.cos(t1) * u[0][1]
    un2 = -math.sin(t12) * u[1][0] + math.cos(t12) * u[1][1]
    lever = ARM.L1 * c2 + ARM.Lc2
    v1 = ARM.Lc1 * dq1 - un1
    v2 = lever * dq1 + ARM.Lc2 * dq2 - un2
    f1, f2 = b1 * v1 * abs(v1), b2 * v2 * abs(v2)
    r1 = tau[0] - cdq1 - (ARM.Lc1 * f1 + lever * f2)
    r2 = tau[1] - cdq2 - ARM.Lc2 * f2
    det = h11 * h22 - h12 * h12  # Cramer's rule: the pure-Python reference only
    return [dq1, dq2, (h22 * r1 - h12 * r2) / det, (h11 * r2 - h12 * r1) / det]


def py_rk4(x: list[float], tau: list[float], u: list[list[float]], dt: float) -> list[float]:
    k1 = py_derivative(x, tau, u)
    k2 = py_derivative([x[i] + 0.5 * dt * k1[i] for i in range(4)], tau, u)
    k3 = py_derivative([x[i] + 0.5 * dt * k2[i] for i in range(4)], tau, u)
    k4 = py_derivative([x[i] + dt * k3[i] for i in range(4)], tau, u)
    return [x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4)]


def py_simulate(steps: int) -> tuple[list[list[float]], list[list[float]]]:
    """MODEL.md 6, in lists: (x_k, a^_k) for k = 0..steps."""
    dt = SC.run.dt
    x, a = [0.0, 0.0, 0.0, 0.0], list(CTRL.a_hat0)
    xs, as_ = [], []
    for k in range(steps + 1):
        t = k * dt
        u = py_fluid(py_centroids(x[0], x[1]), t)
        tau, da = py_control(t, x[:2], x[2:], a)
        xs.append(x)
        as_.append(a)
        if k < steps:
            a = [a[j] + dt * da[j] for j in range(5)]
            x = py_rk4(x, tau, u, dt)
    return xs, as_


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    steps = SC.run.steps
    assert SEA.wave_heading == 0.0 and SEA.dispersion == "paper"
    assert math.isclose(OMEGA, float(ocean.angular_frequency(SEA)), rel_tol=1e-15)

    ref = closed_loop.simulate(SC)
    xs, as_ = py_simulate(steps)
    x_err = float(np.max(np.abs(np.array(xs) - np.concatenate((ref["q"], ref["dq"]), -1))))
    a_err = float(np.max(np.abs(np.array(as_) - ref["a_hat"])))
    print(f"agreement over {steps + 1} steps: max |x - x_py| = {x_err:.2e}, "
          f"max |a^ - a^_py| = {a_err:.2e}")
    if not (x_err < 1e-9 and a_err < 1e-9):
        print("the pure-Python step disagrees with the core: not timing", file=sys.stderr)
        return 1

    def steps_only(sc: Scenario) -> int:
        return sum(1 for _ in closed_loop.steps(sc))

    runs: dict[str, tuple] = {
        "core, closed_loop.simulate (records every step)": (closed_loop.simulate, SC),
        "core, closed_loop.steps (no recording)": (steps_only, SC),
        "pure Python (math, lists)": (py_simulate, steps),
    }
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(args.repeats):
        for name, (f, arg) in runs.items():
            t0 = time.perf_counter()
            f(arg)
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["pure Python (math, lists)"])
    print(f"paper case, {steps + 1} steps, one arm, median of {args.repeats} "
          f"(law mode {law.ControllerParams().mode}):")
    print(f"  {'implementation':52s} {'s/run':>8s} {'steps/s':>9s} {'vs pure Python':>15s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"  {name:52s} {med:8.3f} {(steps + 1) / med:9.0f} {base / med:14.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
