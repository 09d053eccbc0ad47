"""Batched parameters: one call steps N arms with different gains, seas and arms.

Every core function takes parameters whose fields hold one value per arm (arrays
of shape (N,) or (N, k), built by ``scenario.stack_params``); the batched result
must equal N single calls (the same equations, elementwise), here to 1e-12.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import law
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import (
    Scenario,
    batch_shape,
    initial_states,
    stack_params,
    stack_scenarios,
)
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.config import RunParams
from uw_ocean_env import ocean

N = 8
STEPS = 300


def _scenarios(mode: str, seed: int = 600) -> list[Scenario]:
    """N paper-case variants: gains, Gamma scale, current speed and direction, wave
    amplitude and length, added mass and drag scale all differ from arm to arm."""
    rng = np.random.default_rng(seed)
    base = Scenario()
    out = []
    for _ in range(N):
        speed, heading = rng.uniform(0.0, 1.0), rng.uniform(-np.pi, np.pi)
        sea = ocean.OceanParams(current=(speed * np.cos(heading), speed * np.sin(heading), 0.0),
                                wave_amplitude=rng.uniform(0.0, 1.0),
                                wave_length=rng.uniform(6.0, 30.0))
        mass, drag = rng.uniform(0.5, 1.5), rng.uniform(0.5, 2.0)
        arm = dataclasses.replace(base.arm, m_ad1=2.0 * mass, m_ad2=1.5 * mass,
                                  I_ad1=0.1 * mass, I_ad2=0.04 * mass,
                                  b1=1.17 * drag, b2=0.34 * drag)
        k, k_d, gamma = rng.uniform(5.0, 20.0), rng.uniform(20.0, 80.0), rng.uniform(0.3, 3.0)
        ctrl = law.ControllerParams(
            K=(k, k), K_D=(k_d, 1.2 * k_d), Gamma=tuple(gamma * g for g in base.controller.Gamma),
            fluid_speed_bound=float(ocean.fluid_speed_bound(sea, arm.base[2])), mode=mode)
        x0 = rng.uniform(-0.1, 0.1, 4)
        run = RunParams(steps=STEPS, initial_q=tuple(x0[:2]), initial_dq=tuple(x0[2:]))
        out.append(Scenario(ocean=sea, arm=arm, run=run, controller=ctrl))
    return out


@pytest.mark.parametrize("mode", ["adaptive_robust", "adaptive", "baseline"])
def test_batched_closed_loop_equals_single_runs(mode: str) -> None:
    """simulate on the stacked scenario equals N single runs to 1e-12, over 300 steps."""
    scenarios = _scenarios(mode)
    batch = stack_scenarios(scenarios)
    assert batch_shape(batch) == (N,)
    out = closed_loop.simulate(batch)
    assert out["q"].shape == (STEPS + 1, N, 2)
    for i, sc in enumerate(scenarios):
        single = closed_loop.simulate(sc)
        for key in ("q", "dq", "tau", "a_hat", "points", "current", "wave", "actual"):
            # Values are O(1e2) at most (tau, a^ with Gamma_4 ~ 360); measured difference 0:
            # the batch runs the same elementwise operations as a single arm.
            assert_allclose(out[key][:, i], single[key], rtol=0, atol=1e-12,
                            err_msg=f"{key}, arm {i}")
    # The arms differ: the batch did not collapse onto one parameter set.
    final = out["q"][-1]
    assert np.min(np.abs(final[:, None] - final[None, :]) + np.eye(N)[..., None]) > 1e-9


def test_batched_core_functions_equal_single_calls() -> None:
    """ocean, plant and law functions with batched parameters equal single calls to 1e-12."""
    scenarios = _scenarios("adaptive_robust", seed=601)
    batch = stack_scenarios(scenarios)
    rng = np.random.default_rng(602)
    x = rng.uniform(-1.0, 1.0, (N, 4))
    q, dq = x[:, :2], x[:, 2:]
    tau = rng.uniform(-5.0, 5.0, (N, 2))
    a_hat = rng.uniform(0.0, 3.0, (N, 5))
    points = paper_arm.hydro_points(q, batch.arm)
    fluid = (ocean.current_velocity(points, 0.7, batch.ocean)
             + ocean.wave_velocity(points, 0.7, batch.ocean))
    results = {
        "wave": ocean.wave_velocity(points, 0.7, batch.ocean),
        "bound": ocean.fluid_speed_bound(batch.ocean, -5.0),
        "acc": paper_arm.joint_acceleration(q, dq, tau, fluid, batch.arm),
        "step": paper_arm.step(x, tau, fluid, 1e-3, batch.arm),
        "actual": paper_arm.actual_parameters(q, batch.arm),
        "control": np.concatenate(law.control(0.7, q, dq, a_hat, batch.controller), -1),
    }
    for i, sc in enumerate(scenarios):
        single_points = paper_arm.hydro_points(q[i], sc.arm)
        single_fluid = (ocean.current_velocity(single_points, 0.7, sc.ocean)
                        + ocean.wave_velocity(single_points, 0.7, sc.ocean))
        expected = {
            "wave": ocean.wave_velocity(single_points, 0.7, sc.ocean),
            "bound": ocean.fluid_speed_bound(sc.ocean, -5.0),
            "acc": paper_arm.joint_acceleration(q[i], dq[i], tau[i], single_fluid, sc.arm),
            "step": paper_arm.step(x[i], tau[i], single_fluid, 1e-3, sc.arm),
            "actual": paper_arm.actual_parameters(q[i], sc.arm),
            "control": np.concatenate(law.control(0.7, q[i], dq[i], a_hat[i], sc.controller)),
        }
        assert_allclose(single_points, points[i], rtol=0, atol=1e-12)
        for key, value in expected.items():
            # Magnitudes <= 1e3 (da^/dt); the same IEEE operations either way.
            assert_allclose(results[key][i], value, rtol=0, atol=1e-12, err_msg=f"{key} {i}")


def test_stack_params_keeps_shared_values_and_refuses_mixed_modes() -> None:
    """Equal fields stay unbatched; differing floats become (N,), tuples (N, k); modes agree."""
    a, b = law.ControllerParams(K=(5.0, 6.0)), law.ControllerParams(K=(7.0, 8.0))
    stacked = stack_params([a, b])
    assert stacked.eps == a.eps and stacked.Gamma == a.Gamma
    assert isinstance(stacked.K, np.ndarray) and stacked.K.shape == (2, 2)
    assert_allclose(stacked.K, [[5.0, 6.0], [7.0, 8.0]], rtol=0, atol=0)
    with pytest.raises(ValueError, match="mode"):
        stack_params([a, law.ControllerParams(mode="baseline")])
    with pytest.raises(ValueError, match="steps"):
        stack_scenarios([Scenario(), Scenario(run=RunParams(steps=10))])
    # All equal: the parameters carry no batch; the initial states give it.
    same = stack_scenarios([Scenario()] * 3)
    assert batch_shape(same) == ()
    assert closed_loop.initial_state(same, initial_states([Scenario()] * 3)).shape == (3, 4)


def test_batched_parameters_are_validated_elementwise() -> None:
    """A batch with one non-physical arm is refused, as a single such arm would be."""
    with pytest.raises(ValueError):
        paper_arm.ArmParams(b1=np.array([1.0, -1.0]))
    with pytest.raises(ValueError):
        ocean.OceanParams(wave_length=np.array([10.0, 0.0]))
    with pytest.raises(ValueError):
        law.ControllerParams(K=np.array([[10.0, 10.0], [10.0, -1.0]]))
    with pytest.raises(ValueError):
        law.ControllerParams(Gamma=np.ones((3, 4)))
