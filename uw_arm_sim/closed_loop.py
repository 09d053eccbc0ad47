"""The one-process closed loop over the core (MODEL.md section 6): the reference run.

Pure numpy. The node graph must reproduce these numbers. Leading batch
dimensions of the initial state broadcast through every step.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uw_arm_controller import law
from uw_arm_sim import plant
from uw_arm_sim.scenario import Scenario
from uw_ocean_env import ocean

Array = NDArray[np.float64]


def fluid_at(points: Array, t: float, p: ocean.OceanParams) -> tuple[Array, Array]:
    """(current, wave velocity) at the points at time t, each (..., P, 3)."""
    return ocean.current_velocity(points, t, p), ocean.wave_velocity(points, t, p)


def simulate(sc: Scenario, x0: Array | None = None) -> dict[str, Array]:
    """Run steps k = 0..N; every array has the step as its first axis.

    Keys: t, q, dq, effort (tau applied over the step that ended at t_k), tau
    (the command at t_k), a_hat (the estimates used for tau_k), qd, dqd, actual,
    points, current, wave.
    """
    n, dt = sc.run.steps, sc.run.dt_ns / 1e9
    x = np.asarray(
        np.concatenate((sc.run.initial_q, sc.run.initial_dq)) if x0 is None else x0,
        dtype=np.float64,
    )
    a_hat = np.broadcast_to(np.asarray(sc.controller.a_hat0), x.shape[:-1] + (5,)).copy()
    out: dict[str, list[Array]] = {k: [] for k in (
        "t", "q", "dq", "effort", "tau", "a_hat", "qd", "dqd", "actual",
        "points", "current", "wave")}
    effort = np.zeros(x.shape[:-1] + (2,))
    for k in range(n + 1):
        t = (k * sc.run.dt_ns) / 1e9
        q, dq = x[..., :2], x[..., 2:]
        points = plant.hydro_points(q, sc.arm)
        current, wave = fluid_at(points, t, sc.ocean)
        qd, dqd, _ = law.desired_trajectory(t)
        tau, a_next = law.step(a_hat, t, q, dq, dt, sc.controller)
        for key, value in (("t", np.float64(t)), ("q", q), ("dq", dq), ("effort", effort),
                           ("tau", tau), ("a_hat", a_hat), ("qd", qd), ("dqd", dqd),
                           ("actual", plant.actual_parameters(q, sc.arm)),
                           ("points", points), ("current", current), ("wave", wave)):
            out[key].append(np.asarray(value))
        if k < n:
            x = plant.step(x, tau, current + wave, dt, sc.arm)
            effort, a_hat = tau, a_next
    return {k: np.stack(v) for k, v in out.items()}
