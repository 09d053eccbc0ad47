"""The one-process closed loop for a described arm (MODEL.md 6): the n-link reference.

Pure numpy. The same sequence as ``uw_arm_sim.experiment.closed_loop`` for the paper case: at
t_k the fluid at the hydro points, tau_k and theta^_{k+1} from the n-link law, then
one RK4 step of the arm. The node graph must reproduce these numbers.
"""
from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uw_arm_controller import nlink
from uw_arm_sim.experiment.arm_scenario import ArmScenario
from uw_arm_sim.model import dynamics, limits, linear_params
from uw_ocean_env import ocean

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ArmStep:
    """What step k sees and commands."""

    k: int
    t: float  #: t_k, s
    x: Array  #: (q_k, dq_k), (..., 2n)
    theta_hat: Array  #: the estimates used for tau_k
    effort: Array  #: tau_{k-1} (0 at k = 0)
    tau: Array  #: tau_k, (..., n)
    points: Array  #: the hydro points at q_k, (..., P, 3)
    current: Array  #: (..., P, 3)
    wave: Array  #: (..., P, 3)


def structure(sc: ArmScenario) -> linear_params.Structure:
    """The estimated parameters of the scenario's arm (the controller's base parameters)."""
    return linear_params.structure(sc.model)


def initial_state(sc: ArmScenario) -> Array:
    """x_0 = (q_0, dq_0), (2n,)."""
    return np.concatenate((np.asarray(sc.run.initial_q, dtype=np.float64),
                           np.asarray(sc.run.initial_dq, dtype=np.float64)))


def steps(sc: ArmScenario, x0: Array | None = None) -> Iterator[ArmStep]:
    """Steps k = 0..N, in order, computed as they are consumed.

    ``x0`` of shape (B, 2n) runs B copies of the arm at once; the ocean and the
    controller may then hold one value per copy in any field, and the true arm may be
    one per copy (``stack_arm_scenarios``: ``true_arms``).
    """
    model, ctrl = sc.model, sc.controller
    arms = dynamics.true_arms(sc.true_models()) if sc.true_arms else None
    assert ctrl is not None
    st = structure(sc)
    n, dt = model.dof, sc.run.dt_ns / 1e9
    x = initial_state(sc) if x0 is None else np.asarray(x0, dtype=np.float64)
    theta = linear_params.parameters(x[..., :n], model, st, dry=True)
    effort = np.zeros(x.shape[:-1] + (n,))
    currents = ocean.CurrentProcess(sc.ocean, x.shape[:-1])
    # the joints' limits, as the controller and the plant apply them
    bounds = limits.effort_bounds(sc.description)
    stops = limits.position_bounds(sc.description) \
        if sc.joint_stops or sc.description.joint_stops else None
    truth = _true_parameters(sc, st)
    previous = None  # (dq_{k-1}, tau_{k-1}): the last step, for the composite update
    for k in range(sc.run.steps + 1):
        t = (k * sc.run.dt_ns) / 1e9
        q, dq = x[..., :n], x[..., n:]
        points = dynamics.hydro_points(q, model)
        current = ocean.uniform_current(points, currents.value())
        wave = ocean.wave_velocity(points, t, sc.ocean)
        theta = truth(q, theta)
        tau, theta_next = nlink.step(theta, t, q, dq, dt, model, st, ctrl, previous)
        # the joints apply what their effort limits allow; the estimates hold meanwhile
        tau, theta_next = limits.hold_when_saturated(tau, theta, theta_next, bounds)
        yield ArmStep(k, t, x, theta, effort, tau, points, current, wave)
        if k < sc.run.steps:
            x = limits.stop_at_limits(dynamics.step(x, tau, current + wave, dt, model, arms),
                                      stops)
            effort, theta, previous = tau, theta_next, (dq, tau)
            currents.advance(dt)


def _true_parameters(sc: ArmScenario, st: linear_params.Structure
                     ) -> Callable[[Array, Array], Array]:
    """theta^ -> the estimates the law runs on at q: the true arm's parameters where the
    mode is true_model (each copy's own true arm, ``sc.true_arms``), else theta^."""
    ctrl = sc.controller
    assert ctrl is not None
    if not np.any(np.asarray(ctrl.mode) == "true_model"):
        return lambda q, theta: theta
    if not sc.true_arms:
        return lambda q, theta: nlink.held_estimates(theta, q, sc.model, st, ctrl)
    models = sc.true_models()

    def per_copy(q: Array, theta: Array) -> Array:
        actual = np.stack([linear_params.parameters(q[i], m, st) for i, m in enumerate(models)])
        return np.where((np.asarray(ctrl.mode) == "true_model")[..., None], actual, theta)
    return per_copy


def simulate(sc: ArmScenario) -> dict[str, Array]:
    """Run steps k = 0..N; every array has the step as its first axis.

    Keys: t, q, dq, effort, tau, theta_hat, qd, dqd, actual (the true values of the
    estimated parameters at q_k), points, current, wave, ee (end effector), ee_d
    (the end effector at qd).
    """
    assert sc.controller is not None
    model, st = sc.model, structure(sc)
    n = model.dof
    out: dict[str, list[Array]] = {k: [] for k in (
        "t", "q", "dq", "effort", "tau", "theta_hat", "qd", "dqd", "actual", "points",
        "current", "wave", "ee", "ee_d")}
    for s in steps(sc):
        q, dq = s.x[:n], s.x[n:]
        qd, dqd, _ = nlink.desired_trajectory(s.t, sc.controller)
        for key, value in (("t", np.float64(s.t)), ("q", q), ("dq", dq), ("effort", s.effort),
                           ("tau", s.tau), ("theta_hat", s.theta_hat), ("qd", qd),
                           ("dqd", dqd), ("actual", linear_params.parameters(q, model, st)),
                           ("points", s.points), ("current", s.current), ("wave", s.wave),
                           ("ee", dynamics.end_effector(q, model)),
                           ("ee_d", dynamics.end_effector(qd, model))):
            out[key].append(np.asarray(value))
    return {k: np.stack(v) for k, v in out.items()}
