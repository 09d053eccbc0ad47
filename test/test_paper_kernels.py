"""The compiled closed-loop step of the paper arm equals the numpy reference.

``closed_loop.steps(..., compiled=True)`` steps a batch by
``uw_arm_sim.model.paper_kernels.closed_loop_step``; ``compiled=False`` by the numpy
modules (paper_arm, ocean, law). Every field of every step must agree to 1e-12
relative (assert_allclose rtol=1e-12; atol=1e-13 only for entries that are 0 up to
roundoff, e.g. s near the trajectory). The kernel makes the reference's IEEE operations
in the reference's order: the difference measured here is 0.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose
from test_kernels import NO_PYTHON_FMA, needs_jit

from uw_arm_controller import law
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import Scenario, initial_states, stack_scenarios
from uw_arm_sim.model import paper_kernels
from uw_arm_sim.model.config import RunParams
from uw_ocean_env import ocean

N = 12
STEPS = 400
FIELDS = ("x", "a_hat", "effort", "tau", "points", "current", "wave")


def _scenarios(mode: str, seed: int, **sea: object) -> list[Scenario]:
    """N paper-case variants: waves and current on, every kind of parameter per arm."""
    rng = np.random.default_rng(seed)
    base = Scenario()
    out = []
    for _ in range(N):
        speed, heading = rng.uniform(0.0, 1.0), rng.uniform(-np.pi, np.pi)
        depth = rng.uniform(5.0, 12.0)
        water = ocean.OceanParams(
            current=(speed * np.cos(heading), speed * np.sin(heading), rng.uniform(-0.1, 0.1)),
            wave_amplitude=rng.uniform(0.1, 0.6), wave_length=rng.uniform(6.0, 30.0),
            depth=depth, wave_heading=rng.uniform(-np.pi, np.pi), **sea)  # type: ignore[arg-type]
        f = rng.uniform(0.5, 1.5, 8)
        arm = dataclasses.replace(
            base.arm, m1=8.0 * f[0], I2=0.067 * (0.5 + f[1]), L1=0.5 * f[2], Lc2=0.2 * f[3],
            m_ad1=2.0 * f[4], m_ad2=1.5 * f[4], I_ad1=0.1 * f[5], I_ad2=0.04 * f[5],
            b1=1.17 * f[6], b2=0.34 * f[7],
            base=(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), -depth + rng.uniform(0, 2)))
        k, k_d = rng.uniform(5.0, 20.0, 2), rng.uniform(20.0, 80.0, 2)
        ctrl = law.ControllerParams(
            K=tuple(k), K_D=tuple(k_d),
            Gamma=tuple(g * rng.uniform(0.3, 3.0) for g in base.controller.Gamma),
            eps=rng.uniform(0.005, 0.05), a_hat0=tuple(rng.uniform(0.0, 2.0, 5)),
            fluid_speed_bound=float(ocean.fluid_speed_bound(water, arm.base[2])),
            L1=arm.L1, Lc2=arm.Lc2, mode=mode)
        x0 = rng.uniform(-0.3, 0.3, 4)
        run = RunParams(steps=STEPS, initial_q=tuple(x0[:2]), initial_dq=tuple(x0[2:]))
        out.append(Scenario(ocean=water, arm=arm, run=run, controller=ctrl))
    return out


def assert_same_runs(sc: Scenario, x0: np.ndarray | None) -> int:
    """Run both paths; every field of every step equal (1e-12 relative); the step count."""
    count = 0
    for fast, ref in zip(closed_loop.steps(sc, x0, compiled=True),
                         closed_loop.steps(sc, x0, compiled=False), strict=True):
        assert (fast.k, fast.t) == (ref.k, ref.t)
        for name in FIELDS:
            a, b = getattr(fast, name), getattr(ref, name)
            assert a.shape == b.shape, name
            assert_allclose(a, b, rtol=1e-12, atol=1e-13, err_msg=f"{name}, step {ref.k}")
        count += 1
    return count


@pytest.mark.parametrize("mode", law.MODES)
def test_compiled_batch_equals_the_numpy_batch(mode: str) -> None:
    """Waves, a 3-D current and every parameter differing per arm, 400 steps."""
    scenarios = _scenarios(mode, seed=700 + law.MODES.index(mode))
    assert assert_same_runs(stack_scenarios(scenarios), initial_states(scenarios)) == STEPS + 1


def test_compiled_batch_equals_the_numpy_batch_with_a_varying_current() -> None:
    """The Gauss-Markov current (advanced in numpy, read by the kernel each step)."""
    scenarios = _scenarios("adaptive_robust", seed=710, current_time_constant=0.5,
                           current_sigma=0.2, current_max_speed=2.0, current_seed=3)
    assert_same_runs(stack_scenarios(scenarios), initial_states(scenarios))


@pytest.mark.parametrize("mode", ["adaptive_robust", "baseline"])
def test_compiled_equals_numpy_for_shared_parameters_and_a_2d_batch(mode: str) -> None:
    """Parameters shared by all arms (floats), constant added mass, batch shape (2, 3)."""
    sc = Scenario(arm=dataclasses.replace(Scenario().arm, configuration_dependent=False),
                  run=RunParams(steps=200), controller=law.ControllerParams(mode=mode))
    x0 = np.random.default_rng(720).uniform(-0.5, 0.5, (2, 3, 4))
    assert_same_runs(sc, x0)
    assert_same_runs(dataclasses.replace(sc, arm=Scenario().arm), x0)


def test_a_batch_steps_compiled_and_one_arm_in_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    """The default: compiled for a batch; one arm (the nodes' and the paper table's path)
    never reaches the kernel."""
    calls = []
    kernel = paper_kernels.closed_loop_step
    monkeypatch.setattr(paper_kernels, "closed_loop_step",
                        lambda *a: (calls.append(1), kernel(*a))[1])
    sc = Scenario(run=RunParams(steps=5))
    assert len(list(closed_loop.steps(sc))) == 6 and not calls
    assert len(list(closed_loop.steps(sc, np.zeros((3, 4))))) == 6 and len(calls) == 6


@needs_jit("Python's math.cos(inf) raises ValueError where the compiled kernel gives NaN")
def test_a_diverged_arm_gives_nan_in_both_paths_not_an_error() -> None:
    """A non-finite state propagates as inf/NaN (IEEE), as numpy does, arm by arm."""
    x0 = np.zeros((3, 4))
    x0[1, 2] = np.inf
    sc = Scenario(run=RunParams(steps=3))
    last = [list(closed_loop.steps(sc, x0, compiled=c))[-1] for c in (True, False)]
    assert not np.all(np.isfinite(last[0].x[1])) and np.all(np.isfinite(last[0].x[[0, 2]]))
    assert_allclose(last[0].x, last[1].x, rtol=1e-12, atol=1e-13, equal_nan=True)


@needs_jit("it counts the compiled versions of numba's dispatchers; " + NO_PYTHON_FMA)
def test_warm_up_compiles_the_version_closed_loop_calls() -> None:
    """kernels.warm_up (run by scripts/setup_venv.sh) leaves nothing to compile for a run."""
    paper_kernels.warm_up()
    list(closed_loop.steps(Scenario(run=RunParams(steps=2)), np.zeros((2, 4))))
    list(closed_loop.steps(Scenario(run=RunParams(steps=2)), np.zeros((2, 3, 4))))
    assert len(paper_kernels.closed_loop_step.signatures) == 1
