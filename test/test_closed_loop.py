"""The one-process closed loop (MODEL.md sections 6, 7) and the paper-case scenario."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import law
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import Scenario, load_scenario
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.config import RunParams
from uw_ocean_env import ocean

PAPER_CASE = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"
Run = dict[str, np.ndarray]


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, tuple[Scenario, Run]]:
    """The paper case, 3 s, with and without adaptation and the robust term."""
    runs = {}
    for mode in ("adaptive_robust", "baseline"):
        sc = load_scenario(PAPER_CASE, mode=mode)
        runs[mode] = (sc, closed_loop.simulate(sc))
    return runs


def _cartesian_rms_error(sc: Scenario, out: Run) -> float:
    """RMS over the run of |end effector(q) - end effector(qd)|, m."""
    err = paper_arm.end_effector(out["q"], sc.arm) - paper_arm.end_effector(out["qd"], sc.arm)
    return float(np.sqrt(np.mean(np.sum(err**2, axis=-1))))


def test_yaml_paper_case_equals_dataclass_defaults() -> None:
    """config/paper_case.yaml is exactly Scenario(): the defaults are the paper case."""
    # Exact: the file's numbers are the defaults' decimals, and the values it leaves out
    # (a^(0), V_f) are the defaults themselves; nothing is computed twice.
    assert load_scenario(PAPER_CASE) == Scenario()
    assert load_scenario(PAPER_CASE, mode="baseline") == dataclasses.replace(
        Scenario(), controller=law.ControllerParams(mode="baseline"))


def test_paper_case_runs_3001_steps(paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """Steps k = 0..3000 at t_k = k ms: every recorded array has 3001 rows."""
    sc, out = paper_runs["adaptive_robust"]
    assert sc.run.steps == 3000
    for key, value in out.items():
        assert value.shape[0] == 3001, key
    assert_allclose(out["t"], np.arange(3001) * 1e-3, rtol=0, atol=1e-15)
    assert out["q"].shape == (3001, 2)
    assert out["a_hat"].shape == (3001, 5)
    assert out["points"].shape == (3001, 2, 3)
    assert np.all(np.isfinite(out["q"])) and np.all(np.isfinite(out["a_hat"]))


def test_adaptive_robust_tracks_better_than_baseline(
        paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """Fig. 3: the Cartesian RMS tracking error is smaller with adaptation and the robust term."""
    rms = {mode: _cartesian_rms_error(*run) for mode, run in paper_runs.items()}
    # Measured: 4.02 mm (adaptive_robust) against 6.59 mm (baseline), a ratio of 0.61.
    assert rms["adaptive_robust"] < 0.75 * rms["baseline"]
    assert rms["adaptive_robust"] < 5e-3


def test_the_paper_table_does_not_move(paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """The paper case's table (README, MODEL.md's numbers): RMS / max Cartesian error of
    adaptive_robust 4.022 / 9.452 mm and of the baseline 6.589 / 13.536 mm, as printed (to
    half a micrometre): the n-link law's new gains do not reach the paper case's law."""
    table = {"adaptive_robust": (4.022, 9.452), "baseline": (6.589, 13.536)}
    for mode, (rms, peak) in table.items():
        sc, out = paper_runs[mode]
        err = paper_arm.end_effector(out["q"], sc.arm) - paper_arm.end_effector(out["qd"], sc.arm)
        norm = np.linalg.norm(err, axis=-1)
        assert_allclose(1e3 * np.sqrt(np.mean(norm**2)), rms, rtol=0, atol=5e-4, err_msg=mode)
        assert_allclose(1e3 * norm.max(), peak, rtol=0, atol=5e-4, err_msg=mode)


def test_estimates_start_at_a_hat0(paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """a^ at k = 0 is a^(0); the baseline holds it for the whole run, the adaptive law does not."""
    for sc, out in paper_runs.values():
        assert_allclose(out["a_hat"][0], sc.controller.a_hat0, rtol=0, atol=0)
    sc, out = paper_runs["baseline"]
    assert_allclose(out["a_hat"], np.broadcast_to(sc.controller.a_hat0, (3001, 5)),
                    rtol=0, atol=0)
    _, out = paper_runs["adaptive_robust"]
    assert np.max(np.abs(out["a_hat"][-1] - out["a_hat"][0])) > 1e-2


def test_effort_is_the_previous_command(paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """effort[0] = 0 (nothing applied before t_0) and effort[k] = tau[k-1] (zero-order hold)."""
    for _, out in paper_runs.values():
        assert_allclose(out["effort"][0], 0.0, rtol=0, atol=0)
        assert_allclose(out["effort"][1:], out["tau"][:-1], rtol=0, atol=0)


def test_recorded_quantities_are_consistent(paper_runs: dict[str, tuple[Scenario, Run]]) -> None:
    """points are the centroids at q_k; current, wave the ocean there at t_k; qd, actual match."""
    sc, out = paper_runs["adaptive_robust"]
    assert_allclose(out["points"], paper_arm.hydro_points(out["q"], sc.arm), rtol=0, atol=1e-15)
    t = out["t"]
    wave = ocean.wave_velocity(out["points"], t, sc.ocean)
    assert_allclose(out["wave"], wave, rtol=0, atol=1e-15)
    assert_allclose(out["current"], ocean.current_velocity(out["points"], t, sc.ocean),
                    rtol=0, atol=0)  # the steady u_c copied to every point: exact
    assert np.max(np.abs(out["wave"])) > 0.05  # the waves do reach the arm (u_wa = 0.107)
    qd, dqd, _ = law.desired_trajectory(t)
    assert_allclose(out["qd"], qd, rtol=0, atol=1e-15)
    assert_allclose(out["dqd"], dqd, rtol=0, atol=1e-15)
    # One state per step there, the whole run at once here: the same elementwise code, but
    # numpy does not promise that its CPU-dispatched cos rounds a lone value as it does a
    # strided column's (measured here: equal); 1e-14 relative is a few ulp of a1..b2.
    assert_allclose(out["actual"], paper_arm.actual_parameters(out["q"], sc.arm), rtol=1e-14,
                    atol=1e-15)


def test_simulate_follows_the_step_order_of_model_section_6() -> None:
    """A loop written from MODEL.md 6 (fluid at the centroids at t_k, tau_k with a^_k, Euler
    update, one RK4 step holding tau_k and the fluid) gives the same numbers."""
    sc = dataclasses.replace(Scenario(), run=RunParams(steps=100))
    out = closed_loop.simulate(sc)
    dt = sc.run.dt
    x, a_hat = np.zeros(4), np.asarray(sc.controller.a_hat0)
    for k in range(sc.run.steps + 1):
        t = k * dt
        assert_allclose(x, np.concatenate((out["q"][k], out["dq"][k])), rtol=0, atol=1e-12)
        assert_allclose(a_hat, out["a_hat"][k], rtol=0, atol=1e-12)
        points = paper_arm.centroids(x[:2], sc.arm)
        fluid = (ocean.current_velocity(points, t, sc.ocean)
                 + ocean.wave_velocity(points, t, sc.ocean))
        tau, da = law.control(t, x[:2], x[2:], a_hat, sc.controller)
        assert_allclose(tau, out["tau"][k], rtol=0, atol=1e-12)
        a_hat = a_hat + dt * da
        x = paper_arm.step(x, tau, fluid, dt, sc.arm)


def test_batched_simulate_equals_single_runs() -> None:
    """simulate with x0 of shape (3, 4) equals three single runs to 1e-12."""
    sc = dataclasses.replace(Scenario(), run=RunParams(steps=200))
    rng = np.random.default_rng(200)
    x0 = np.concatenate((rng.uniform(-0.1, 0.1, (3, 2)), rng.uniform(-0.2, 0.2, (3, 2))), -1)
    batched = closed_loop.simulate(sc, x0)
    assert batched["q"].shape == (201, 3, 2)
    assert batched["a_hat"].shape == (201, 3, 5)
    for i in range(3):
        single = closed_loop.simulate(sc, x0[i])
        for key in ("q", "dq", "tau", "effort", "a_hat", "points", "wave", "actual"):
            assert_allclose(batched[key][:, i], single[key], rtol=0, atol=1e-12, err_msg=key)
    # The three initial states are distinct, so the runs differ (the batch is not collapsed).
    assert np.max(np.abs(batched["q"][-1, 0] - batched["q"][-1, 1])) > 1e-6


def test_default_initial_state_is_rest_at_zero() -> None:
    """x0 = None starts from q = 0, dq = 0 (MODEL.md 4): the same as passing zeros."""
    sc = dataclasses.replace(Scenario(), run=RunParams(steps=20))
    default, explicit = closed_loop.simulate(sc), closed_loop.simulate(sc, np.zeros(4))
    assert_allclose(default["q"][0], 0.0, rtol=0, atol=0)
    # Exact: both start from the same zeros of the same shape and take the same path
    for key in ("q", "dq", "tau", "a_hat"):
        assert_allclose(default[key], explicit[key], rtol=0, atol=0, err_msg=key)
