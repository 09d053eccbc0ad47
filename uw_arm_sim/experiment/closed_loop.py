"""The one-process closed loop over the core (MODEL.md section 6): the reference run.

Pure numpy. The node graph must reproduce these numbers. Leading batch
dimensions of the initial state broadcast through every step, and so do those of
batched parameters (``uw_arm_sim.experiment.scenario.stack_scenarios``): one run steps N arms
with different gains, seas and arms. A batch steps by default in one compiled call a step
(``uw_arm_sim.model.paper_kernels``), equal to the numpy path to 1e-12; one arm always
steps in numpy, as the nodes do.
"""
from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_controller import law
from uw_arm_sim.experiment.scenario import Scenario, batch_shape
from uw_arm_sim.model import kernels, paper_arm, paper_kernels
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


class _CompiledStep:
    """Step k of MODEL.md 6 for a batch by paper_kernels.closed_loop_step: the scenario's
    parameters as per-arm tables, built once."""

    def __init__(self, sc: Scenario, shape: tuple[int, ...]) -> None:
        self.shape, self.n = shape, int(np.prod(shape, dtype=np.int64))
        arm, ctrl, sea = sc.arm, sc.controller, sc.ocean
        base = self._columns(arm.base, 3)
        self.arm = self._table([getattr(arm, name) for name in paper_kernels.ARM_COLUMNS[:-3]]
                               + base)
        self.ctrl = self._table(self._columns(ctrl.K, 2) + self._columns(ctrl.K_D, 2)
                                + self._columns(ctrl.Gamma, 5)
                                + [ctrl.eps, ctrl.fluid_speed_bound, ctrl.L1, ctrl.Lc1,
                                   ctrl.Lc2])
        # eq. 9 at the arm's height bz, as ocean.wave_velocity evaluates it
        k, omega = ocean.wave_number(sea), ocean.angular_frequency(sea)
        heading = np.asarray(sea.wave_heading, dtype=np.float64)
        scale = sea.wave_amplitude * omega / np.sinh(k * sea.depth)
        above_bed = k * (base[2] + sea.depth)
        self.sea = self._table([k, omega, np.cos(heading), np.sin(heading),
                                scale * np.cosh(above_bed), scale * np.sinh(above_bed)])
        self.mode = law.MODES.index(ctrl.mode)
        self.configuration_dependent = bool(arm.configuration_dependent)
        self._current: tuple[Array, Array] | None = None

    @staticmethod
    def _columns(value: ArrayLike, size: int) -> list[Array]:
        v = np.asarray(value, dtype=np.float64)
        return [v[..., i] for i in range(size)]

    def _table(self, columns: Sequence[ArrayLike]) -> Array:
        """(n, len(columns)): each column broadcast to the batch, one row per arm."""
        out = np.empty((self.n, len(columns)))
        for i, column in enumerate(columns):
            out[:, i] = np.broadcast_to(np.asarray(column, dtype=np.float64),
                                        self.shape).reshape(self.n)
        return out

    def _rows(self, a: Array, size: int) -> Array:
        return kernels.arg(np.broadcast_to(a, self.shape + (size,)).reshape(self.n, size))

    def __call__(self, t: float, dt: float, advance: bool, x: Array, a_hat: Array,
                 current: Array) -> tuple[Array, ...]:
        """(points, current, wave, tau_k, a^_{k+1}, x_{k+1}) at step k, batch shape first."""
        if self._current is None or self._current[0] is not current:
            self._current = (current, self._rows(current, 3))
        qd, dqd, ddqd = law.desired_trajectory(t)
        n = self.n
        points, at_points, wave = np.empty((n, 2, 3)), np.empty((n, 2, 3)), np.empty((n, 2, 3))
        tau, a_next, x_next = np.empty((n, 2)), np.empty((n, 5)), np.empty((n, 4))
        paper_kernels.closed_loop_step(
            float(t), float(dt), advance, np.concatenate((qd, dqd, ddqd)), self._rows(x, 4),
            self._rows(a_hat, 5), self._current[1], self.arm, self.ctrl, self.sea, self.mode,
            self.configuration_dependent, points, at_points, wave, tau, a_next, x_next)
        return tuple(a.reshape(self.shape + a.shape[1:])
                     for a in (points, at_points, wave, tau, a_next, x_next))


def steps(sc: Scenario, x0: ArrayLike | None = None,
          compiled: bool | None = None) -> Iterator[Step]:
    """Steps k = 0..N of MODEL.md 6, in order, computed as they are consumed.

    ``compiled``: step by the numba kernel; None: for a batch (x0 or the parameters with
    a batch shape), not for one arm; False: the numpy reference.
    """
    n, dt = sc.run.steps, sc.run.dt_ns / 1e9
    x = initial_state(sc, x0)
    a_hat = np.broadcast_to(np.asarray(sc.controller.a_hat0), x.shape[:-1] + (5,)).copy()
    effort = np.zeros(x.shape[:-1] + (2,))
    water = ocean.CurrentProcess(sc.ocean, x.shape[:-1])  # advanced once a step, as the node
    kernel = _CompiledStep(sc, x.shape[:-1]) if (
        x.ndim > 1 if compiled is None else compiled) else None
    for k in range(n + 1):
        t = (k * sc.run.dt_ns) / 1e9
        if k > 0:
            water.advance(dt)
        if kernel is None:
            q, dq = x[..., :2], x[..., 2:]
            points = paper_arm.hydro_points(q, sc.arm)
            current, wave = fluid_at(points, t, sc.ocean, water.value())
            tau, a_next = law.step(a_hat, t, q, dq, dt, sc.controller)
        else:
            points, current, wave, tau, a_next, x_next = kernel(t, dt, k < n, x, a_hat,
                                                                water.value())
        yield Step(k, t, x, a_hat, effort, tau, points, current, wave)
        if k < n:
            x = paper_arm.step(x, tau, current + wave, dt, sc.arm) if kernel is None \
                else x_next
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
