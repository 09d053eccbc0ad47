"""How well each mode of the n-link law tracks, and how well its estimates predict.

Pure numpy. One arm scenario, its modes (nlink.MODES) stepped side by side as copies
(arm_loop.steps), every copy from rest at q0. Per mode and per end time T:

- the RMS and the largest end-effector error |ee(q) - ee(qd)| over steps with t <= T (m);
- the prediction error: the RMS over the last period of qd before T of
  |Y (theta^ - theta)|, Y the regressor the law used at the step and theta the true
  arm's parameters at q (Y theta is the true model's torque, eq. 22), over the same RMS
  for the nominal estimates theta^(0): 1 for the baseline, 0 for true_model;
- the largest |theta^_j| of the run over the largest |theta_j| (bounded estimates).

A copy diverged at the first step whose state is not finite or whose joint speed
passes ``max_speed``; its figures for the end times from that step on are then NaN.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uw_arm_controller import nlink
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import ArmScenario
from uw_arm_sim.model import dynamics, linear_params

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Tracking:
    """The figures of one arm's modes: axis 0 the end times, axis 1 the modes."""

    modes: tuple[str, ...]
    ends: tuple[float, ...]  #: s
    rms: Array  #: m, (E, M)
    max: Array  #: m, (E, M)
    prediction: Array  #: the prediction error over the nominal's, (E, M)
    estimate_size: Array  #: max |theta^_j| of the run over max |theta_j|, (M,)
    diverged: tuple[int | None, ...]  #: the step each mode diverged at, None if it did not


def track(sc: ArmScenario, ends: Sequence[float], max_speed: float,
          modes: Sequence[str] = nlink.MODES) -> Tracking:
    """Run the scenario up to max(ends) under each mode (its gains as given); max_speed
    (rad/s) as the plant's ``max_joint_speed``."""
    assert sc.controller is not None
    dt = sc.run.dt_ns / 1e9
    steps = int(round(max(ends) / dt))
    ctrl = dataclasses.replace(sc.controller, mode=np.array(modes))  # type: ignore[arg-type]
    sc = dataclasses.replace(sc, controller=ctrl, run=dataclasses.replace(sc.run, steps=steps))
    model, st, n, m = sc.model, arm_loop.structure(sc), sc.description.dof, len(modes)
    period = 2.0 * np.pi / ctrl.omega
    end_steps = np.array([int(round(e / dt)) for e in ends])
    window_start = np.array([int(round(max(e - period, 0.0) / dt)) for e in ends])
    sum_sq, max_sq = np.zeros((len(ends), m)), np.zeros((len(ends), m))
    pred, nominal = np.zeros((len(ends), m)), np.zeros((len(ends), m))
    theta0 = None
    largest, largest_true = np.zeros(m), 0.0
    diverged: list[int | None] = [None] * m
    x0 = np.broadcast_to(arm_loop.initial_state(sc), (m, 2 * n)).copy()
    with np.errstate(all="ignore"):  # a diverging copy is recorded, not warned about
        for s in arm_loop.steps(sc, x0):
            q, dq = s.x[:, :n], s.x[:, n:]
            qd = nlink.desired_trajectory(s.t, ctrl)[0]
            e = dynamics.end_effector(q, model) - dynamics.end_effector(qd, model)
            sq = np.sum(e * e, axis=-1)
            du_r, ddu_r, _ = nlink.reference(s.t, q, dq, ctrl)
            y = linear_params.regressor(q, dq, du_r, ddu_r, model, st)
            theta = _actual(sc, q, st)
            theta0 = s.theta_hat.copy() if theta0 is None else theta0
            p_sq = _norm_sq(np.einsum("bij,bj->bi", y, s.theta_hat - theta))
            n_sq = _norm_sq(np.einsum("bij,bj->bi", y, theta0 - theta))
            before = (s.k <= end_steps)[:, None]  # where, not a product: 0 * NaN is NaN
            sum_sq = np.where(before, sum_sq + sq, sum_sq)
            max_sq = np.where(before, np.maximum(max_sq, sq), max_sq)
            inside = before & (s.k >= window_start)[:, None]
            pred = np.where(inside, pred + p_sq, pred)
            nominal = np.where(inside, nominal + n_sq, nominal)
            largest = np.maximum(largest, np.max(np.abs(s.theta_hat), axis=-1))
            largest_true = max(largest_true, float(np.max(np.abs(theta))))
            ok = np.all(np.isfinite(s.x), axis=-1) & (np.max(np.abs(dq), axis=-1) <= max_speed)
            for i in np.flatnonzero(~ok):
                diverged[i] = s.k if diverged[i] is None else diverged[i]
    last = np.array([steps + 1 if d is None else d for d in diverged])
    nan = np.where(end_steps[:, None] >= last, np.nan, 1.0)  # windows the divergence reached
    return Tracking(tuple(modes), tuple(float(e) for e in ends),
                    nan * np.sqrt(sum_sq / (end_steps + 1)[:, None]), nan * np.sqrt(max_sq),
                    nan * np.sqrt(pred / np.maximum(nominal, 1e-300)),
                    nan[-1] * largest / max(largest_true, 1e-300), tuple(diverged))


def _actual(sc: ArmScenario, q: Array, st: linear_params.Structure) -> Array:
    """The true arm's parameters at q, per copy."""
    if sc.true_arms:
        return np.stack([linear_params.parameters(q[i], m, st)
                         for i, m in enumerate(sc.true_models())])
    return linear_params.parameters(q, sc.model, st)


def _norm_sq(v: Array) -> Array:
    return np.sum(v * v, axis=-1)
