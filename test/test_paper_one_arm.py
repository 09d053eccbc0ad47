"""The plant's compiled step of one paper arm is paper_arm.step's, to the rounding of a solve.

``PaperPlant.step`` (the plant node's) runs ``paper_kernels.step``; the one-process
reference (``closed_loop``, one arm) runs the numpy ``paper_arm.step``, whose 2x2 solve is
np.linalg.solve, i.e. whatever LAPACK numpy loads. The kernel restates OpenBLAS's dgesv with
its multiply-adds fused, as OpenBLAS's AVX-512 kernels compute it: there the two give the
same float64 bits (1e6 random steps and every paper scenario checked once). OpenBLAS's other
kernels (Haswell, Zen, Sandybridge, chosen by CPU or OPENBLAS_CORETYPE) round the solve's
multiply-adds apart, and a step differs in its last bits. So a test that must pass on any
machine holds a step within the solve's rounding, and a whole run within 1e-12.
"""
from __future__ import annotations

import numpy as np
import pytest
from test_kernels import NO_PYTHON_FMA, needs_jit

from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.model import paper_arm, paper_kernels
from uw_arm_sim.model.config import RunParams
from uw_arm_sim.plant.model import PaperPlant

pytestmark = needs_jit(NO_PYTHON_FMA)

FLOATS = ("m1", "m2", "I1", "I2", "r1", "r2", "L1", "L2", "Lc1", "Lc2", "m_ad1", "m_ad2",
          "I_ad1", "I_ad2", "b1", "b2")


def _random_arm(rng: np.random.Generator) -> paper_arm.ArmParams:
    """Table 1 and section 5's values, each scaled by 0.3..2, either drag model."""
    while True:
        values = {n: float(getattr(paper_arm.PAPER_ARM, n) * rng.uniform(0.3, 2.0))
                  for n in FLOATS}
        try:
            return paper_arm.ArmParams(**values,
                                       configuration_dependent=bool(rng.random() < 0.7))
        except ValueError:  # m2 + m_ad2 cos q2 or I2 + I_ad2 cos q2 not positive
            continue


def test_compiled_step_equals_numpy_step_to_the_rounding_of_the_solve() -> None:
    """5,000 seeded states, torques, fluid velocities and steps over 50 arms.

    Two backward-stable solves of H* ddq = r differ by a few eps cond(H*) |ddq|; RK4 adds
    ddq to x' times dt. So |x'_compiled - x'_numpy| <= 8 eps (|x'| + cond(H*) dt |dx/dt|),
    elementwise. Measured: at most 0.86 of that bound under OpenBLAS's Haswell, Zen,
    Sandybridge and Prescott kernels, 0 (the same bits) under SkylakeX; a relative error
    of 1e-12 in the torque alone exceeds it.
    """
    eps = np.finfo(np.float64).eps
    rng = np.random.default_rng(14)
    worst = 0.0
    for a in range(50):
        plant = PaperPlant(paper_arm.PAPER_ARM if a == 0 else _random_arm(rng))
        for _ in range(100):
            x = np.concatenate((rng.uniform(-4.0, 4.0, 2), rng.uniform(-6.0, 6.0, 2)))
            tau, u = rng.uniform(-300.0, 300.0, 2), rng.uniform(-2.0, 2.0, (2, 3))
            dt = 1e-3 if rng.random() < 0.8 else float(rng.uniform(1e-4, 2e-2))
            compiled, numpy_step = plant.step(x, tau, u, dt), paper_arm.step(x, tau, u, dt,
                                                                              plant.arm)
            cond = np.linalg.cond(paper_arm.inertia(x[:2], plant.arm))
            dx = paper_arm.state_derivative(x, tau, u, plant.arm)
            bound = 8.0 * eps * (np.abs(numpy_step) + cond * dt * np.abs(dx))
            worst = max(worst, float(np.max(np.abs(compiled - numpy_step) / bound)))
    assert worst <= 1.0, f"{worst:.3g} of the solve's rounding bound"


def test_the_paper_case_through_the_plant_equals_the_reference(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The paper case's 3000 steps with PaperPlant.step in place of paper_arm.step."""
    sc = Scenario()
    reference = closed_loop.simulate(sc)
    plant = PaperPlant(sc.arm)
    monkeypatch.setattr(paper_arm, "step", lambda x, tau, u, dt, arm: plant.step(x, tau, u, dt))
    through_plant = closed_loop.simulate(sc)
    assert sc.run.steps == 3000 and reference.keys() == through_plant.keys()
    for key, value in reference.items():
        np.testing.assert_allclose(through_plant[key], value, rtol=1e-12, atol=1e-15,
                                   err_msg=key)


def test_a_batch_and_a_diverged_state() -> None:
    """A batch of states or of arms steps in numpy; a non-finite state gives NaN, no error."""
    plant = PaperPlant(paper_arm.PAPER_ARM)
    x, tau, u = np.zeros((3, 4)), np.ones((3, 2)), np.zeros((3, 2, 3))
    # Exact: a batch goes to paper_arm.step itself, the same call on the same arrays
    assert np.array_equal(plant.step(x, tau, u, 1e-3),
                          paper_arm.step(x, tau, u, 1e-3, plant.arm))
    batch = PaperPlant(paper_arm.ArmParams(m1=np.array([8.0, 9.0])))
    assert batch.one is None and batch.step(x[:2], tau[:2], u[:2], 1e-3).shape == (2, 4)
    diverged = plant.step(np.array([0.0, 0.0, np.inf, 0.0]), tau[0], u[0], 1e-3)
    assert np.all(np.isnan(diverged))
    with pytest.raises(ValueError, match="one arm"):
        paper_kernels.step(np.zeros(4), np.zeros(3), np.zeros((2, 3)), 1e-3, plant.one)


def test_warm_up_compiles_the_version_the_plant_calls() -> None:
    """kernels.warm_up (run by scripts/setup_venv.sh) leaves nothing to compile for a step."""
    paper_kernels.warm_up()
    plant = PaperPlant(paper_arm.PAPER_ARM)
    plant.step(np.zeros(4), [1.0, 2.0], np.zeros((2, 3)), 1e-3)
    plant.step(np.zeros(4).view()[::1], np.ones(2), np.ones((2, 3)), 5e-4)
    assert len(paper_kernels.step_one.signatures) == 1
    assert len(list(closed_loop.steps(Scenario(run=RunParams(steps=2))))) == 3
