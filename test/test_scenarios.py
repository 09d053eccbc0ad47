"""Every shipped scenario (config/*.yaml) loads, runs, and carries a current fluid speed bound."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from uw_arm_sim.experiment.arm_scenario import arm_name_of
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import load_scenario, scenario_path
from uw_ocean_env.ocean import fluid_speed_bound

CONFIG = Path(__file__).resolve().parents[1] / "config"
#: The paper plant's scenarios; those naming an arm are test_arm_scenario.py's.
SCENARIOS = sorted(p for p in CONFIG.glob("*.yaml") if not arm_name_of(p))


def test_the_scenarios_of_the_issue_are_shipped():
    names = {p.stem for p in SCENARIOS}
    assert {"paper_case", "strong_current", "no_waves"} <= names
    for name in names:
        assert scenario_path(name).stem == name


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_loads_and_runs_a_few_finite_steps(path):
    sc = load_scenario(path)
    steps = 20
    run = simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps)))
    assert run["q"].shape == (steps + 1, 2)
    for key, value in run.items():
        assert np.all(np.isfinite(value)), f"{path.name}: {key} is not finite"
    # The arm moved: the controller drove it along the desired trajectory.
    assert np.max(np.abs(run["q"][-1] - run["q"][0])) > 0.0


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_fluid_speed_bound_is_that_of_its_ocean(path):
    # V_f = |u_c| + u_wa at the base (on the seabed): a scenario that changes the
    # ocean must set the controller's bound to match, not keep the paper's.
    sc = load_scenario(path)
    expected = float(fluid_speed_bound(sc.ocean, sc.arm.base[2]))
    assert float(sc.controller.fluid_speed_bound) == pytest.approx(expected, rel=1e-12, abs=0)


def test_strong_current_and_no_waves_are_what_their_names_say():
    paper = load_scenario(CONFIG / "paper_case.yaml")
    strong = load_scenario(CONFIG / "strong_current.yaml")
    calm = load_scenario(CONFIG / "no_waves.yaml")
    assert tuple(strong.ocean.current) == (1.5, 0.0, 0.0)
    assert float(strong.controller.fluid_speed_bound) == pytest.approx(1.60743, abs=1e-5)
    assert float(calm.ocean.wave_amplitude) == 0.0
    assert float(calm.controller.fluid_speed_bound) == 0.5
    for sc in (strong, calm):  # everything else is the paper's
        assert sc.arm == paper.arm and sc.run == paper.run
        assert dataclasses.replace(sc.controller, fluid_speed_bound=0.0) == \
            dataclasses.replace(paper.controller, fluid_speed_bound=0.0)
