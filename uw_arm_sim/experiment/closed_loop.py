"""The one-process closed loop over the core (MODEL.md section 6): the reference run.

Pure numpy. The node graph must reproduce these numbers. Leading batch
dimensions of the initial state broadcast through every step, and so do those of
batched parameters (``uw_arm_sim.experiment.scenario.stack_scenarios``): one run steps N arms
with different gains, seas and arms.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_controller import law
from uw_arm_sim.experiment.scenario import Scenario, batch_shape
from uw_arm_sim.model import paper_arm
from uw_ocean_env import ocean

Array = NDArray[np.float64]


def fluid_at(points: Array, t: float, p: ocean.OceanParams,
             current: ArrayLike | None = None) -> tuple[Array, Array]:
    """(current, wave velocity) at the points at time t, each (..., P, 3).

    ``current`` is the uniform current now, (..., 3) (``ocean.CurrentProcess.value``);
    None: the steady current u_c.
    """
    u = ocean.current_velocity(points, t, p) if current is None \
        else ocean.uniform_current(points, current)
    return u, ocean.wave_velocity(points, t, p)


@dataclass(frozen=True)
class Step:
    """What step k of MODEL.md 6 sees and commands; every array has the batch shape first."""

    k: int
    t: float  #: t_k, s
    x: Array  #: (q_k, dq_k), (..., 4)
    a_hat: Array  #: a^_k, the estimates used for tau_k, (..., 5)
    effort: Array  #: tau_{k-1}, applied over the step that ended at t_k (0 at k = 0)
    tau: Array  #: tau_k, (..., 2)
    points: Array  #: the centroids at q_k, (..., 2, 3)
    current: Array  #: the current there at t_k, (..., 2, 3)
    wave: Array  #: the wave velocity there at t_k, (..., 2, 3)


def initial_state(sc: Scenario, x0: ArrayLike | None = None) -> Array:
    """x_0 = (q_0, dq_0), broadcast to the batch of the initial state and the parameters."""
    if x0 is None:
        q0, dq0 = np.broadcast_arrays(np.asarray(sc.run.initial_q, dtype=np.float64),
                                      np.asarray(sc.run.initial_dq, dtype=np.float64))
        x = np.concatenate((q0, dq0), axis=-1)
    else:
        x = np.asarray(x0, dtype=np.float64)
    shape = np.broadcast_shapes(x.shape[:-1], batch_shape(sc))
    return np.broadcast_to(x, shape + (4,)).copy()


def steps(sc: Scenario, x0: ArrayLike | None = None) -> Iterator[Step]:
    """Steps k = 0..N of MODEL.md 6, in order, computed as they are consumed."""
    n, dt = sc.run.steps, sc.run.dt_ns / 1e9
    x = initial_state(sc, x0)
    a_hat = np.broadcast_to(np.asarray(sc.controller.a_hat0), x.shape[:-1] + (5,)).copy()
    effort = np.zeros(x.shape[:-1] + (2,))
    water = ocean.CurrentProcess(sc.ocean, x.shape[:-1])  # advanced once a step, as the node
    for k in range(n + 1):
        t = (k * sc.run.dt_ns) / 1e9
        if k > 0:
            water.advance(dt)
        q, dq = x[..., :2], x[..., 2:]
        points = paper_arm.hydro_points(q, sc.arm)
        current, wave = fluid_at(points, t, sc.ocean, water.value())
        tau, a_next = law.step(a_hat, t, q, dq, dt, sc.controller)
        yield Step(k, t, x, a_hat, effort, tau, points, current, wave)
        if k < n:
            x = paper_arm.step(x, tau, current + wave, dt, sc.arm)
            effort, a_hat = tau, a_next


def simulate(sc: Scenario, x0: ArrayLike | None = None) -> dict[str, Array]:
    """Run steps k = 0..N; every array has the step as its first axis.

    Keys: t, q, dq, effort (tau applied over the step that ended at t_k), tau
    (the command at t_k), a_hat (the estimates used for tau_k), qd, dqd, actual,
    points, current, wave.
    """
    out: dict[str, list[Array]] = {k: [] for k in (
        "t", "q", "dq", "effort", "tau", "a_hat", "qd", "dqd", "actual",
        "points", "current", "wave")}
    for st in steps(sc, x0):
        q, dq = st.x[..., :2], st.x[..., 2:]
        qd, dqd, _ = law.desired_trajectory(st.t)
        for key, value in (("t", np.float64(st.t)), ("q", q), ("dq", dq),
                           ("effort", st.effort), ("tau", st.tau), ("a_hat", st.a_hat),
                           ("qd", qd), ("dqd", dqd),
                           ("actual", paper_arm.actual_parameters(q, sc.arm)),
                           ("points", st.points), ("current", st.current), ("wave", st.wave)):
            out[key].append(np.asarray(value))
    return {k: np.stack(v) for k, v in out.items()}
