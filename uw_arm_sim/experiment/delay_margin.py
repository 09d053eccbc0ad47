"""How many steps late a command may be applied before the paper loop goes unstable.

The loop with every command d steps late, linearized along the lockstep reference run:
at step k, x_{k+1} = A_k x_k + B_k F_k x_{k-d}, with A = d step / d x, B = d step / d tau
(the plant's RK4 step, MODEL.md 6) and F = d tau / d x (the law, eq. 34, its estimates
frozen at the reference's). Each step's companion matrix of (x_k, ..., x_{k-d}) has a
spectral radius; the delay margin is the largest d whose radius stays below 1 at every
step looked at. The plant's bound on a command's age (uw_arm_sim.plant.staleness)
is this margin for the paper case (test/test_staleness.py holds the two equal).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from uw_arm_controller import law
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.model import paper_arm

Array = NDArray[np.float64]


def jacobian(f: Callable[[Array], Array], x: Array, h: float) -> Array:
    """d f / d x by central differences of step h."""
    columns = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        columns.append((f(x + e) - f(x - e)) / (2.0 * h))
    return np.stack(columns, axis=-1)


def delayed_radius(a: Array, b_f: Array, delay: int) -> float:
    """Spectral radius of x_{k+1} = a x_k + b_f x_{k-delay}, on (x_k, ..., x_{k-delay})."""
    n = a.shape[0]
    m = np.zeros(((delay + 1) * n, (delay + 1) * n))
    m[:n, :n] = a
    m[:n, delay * n:] += b_f
    m[n:, :delay * n] = np.eye(delay * n)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def loop_matrices(sc: Scenario, ref: dict[str, Array], k: int) -> tuple[Array, Array]:
    """(A, B F) of the reference run's step k: the arm's step and the law, linearized."""
    x = np.concatenate((ref["q"][k], ref["dq"][k]))
    t, a_hat, tau = ref["t"][k], ref["a_hat"][k], ref["tau"][k]
    u = ref["current"][k] + ref["wave"][k]
    dt = sc.run.dt_ns / 1e9
    a = jacobian(lambda z: paper_arm.step(z, tau, u, dt, sc.arm), x, 1e-6)
    b = jacobian(lambda v: paper_arm.step(x, v, u, dt, sc.arm), tau, 1e-4)
    f = jacobian(lambda z: law.control(t, z[:2], z[2:], a_hat, sc.controller)[0], x, 1e-7)
    return a, b @ f


def spectral_radii(sc: Scenario, delays: range, every: int = 25) -> Array:
    """Radius (rows: every ``every``-th step of the reference run; columns: ``delays``)."""
    ref = simulate(sc)
    rows = []
    for k in range(0, ref["t"].size, every):
        a, b_f = loop_matrices(sc, ref, k)
        rows.append([delayed_radius(a, b_f, d) for d in delays])
    return np.asarray(rows)


def delay_margin(sc: Scenario, most: int = 8) -> int:
    """The largest delay (steps, up to ``most``) at which every radius is below 1."""
    worst = spectral_radii(sc, range(most + 1)).max(axis=0)
    unstable = np.flatnonzero(worst >= 1.0)
    return int(unstable[0]) - 1 if unstable.size else most
