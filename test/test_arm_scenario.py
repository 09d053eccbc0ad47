"""Arm files and arm scenarios (uw_arm_sim/experiment/arm_scenario.py): loading, errors, V_f."""
from __future__ import annotations

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from uw_arm_sim.experiment.arm_scenario import arm_name_of, load_arm_scenario
from uw_arm_sim.experiment.scenario import scenario_path
from uw_arm_sim.model import arm, dynamics
from uw_arm_sim.model.arm_files import highest_point, load_description, speed_bound

ARM_SCENARIOS = ("vertical_two_link", "three_link", "paper_arm")


@pytest.mark.parametrize("name", ARM_SCENARIOS)
def test_shipped_arm_scenarios_load_and_state_their_fluid_speed_bound(name):
    path = scenario_path(name)
    sc = load_arm_scenario(path)
    assert arm_name_of(path) == sc.arm_name
    assert len(sc.run.initial_q) == sc.description.dof
    assert len(sc.controller.K) == sc.description.dof
    # The file states V_f; it must be the one its ocean and arm give. Derived again here
    # against the file's decimal: the waves' cosh/sinh (numpy's SIMD loops or libm) and
    # the reach's norms (a BLAS dot) round apart by an ulp from one machine to another.
    assert sc.controller.fluid_speed_bound == pytest.approx(
        speed_bound(sc.description, sc.ocean), rel=1e-14)


def test_paper_arm_file_is_the_paper_description():
    # Exact: the file holds the repr of each value paper_description gives, its volumes
    # pi r r L included (three IEEE multiplications, correctly rounded on any machine).
    assert load_description("paper") == arm.paper_description()


@pytest.mark.parametrize("name", ["paper", "vertical_two_link", "three_link"])
def test_highest_point_bounds_every_hydro_point(name):
    desc = load_description(name)
    model = arm.model_from_description(desc)
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (2000, desc.dof))
    z = dynamics.hydro_points(q, model)[..., 2]
    top = highest_point(desc)
    assert np.max(z) <= top + 1e-12
    if name == "paper":  # a horizontal-plane arm: exact
        assert_allclose(z, -5.0, rtol=0, atol=1e-12)
        assert top == pytest.approx(-5.0, abs=1e-12)


def test_paper_arm_bound_is_the_paper_cases():
    from uw_arm_controller.law import ControllerParams
    from uw_ocean_env.ocean import OceanParams

    # The same sea at z = -5 (the description's hydro points through the compiled
    # kinematics; the paper's base height): a few ulp allowed for the two paths to z.
    assert speed_bound(load_description("paper"), OceanParams()) == pytest.approx(
        ControllerParams().fluid_speed_bound, rel=1e-14)


def write(tmp_path, data, name="arm.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_bad_arm_file_names_the_file_link_and_field(tmp_path):
    data = arm.description_to_dict(arm.paper_description())
    data["links"][1]["mass"] = -1.0
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=r"arm\.yaml.*links\[1\].*mass"):
        load_description(str(path))
    data["links"][1]["mass"] = 5.0
    data["links"][0]["colour"] = "red"
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=r"links\[0\].*unknown keys.*colour"):
        load_description(str(path))
    with pytest.raises(FileNotFoundError, match="no arm 'nonesuch'.*three_link"):
        load_description("nonesuch")


def test_initial_state_must_have_one_value_per_joint(tmp_path):
    text = scenario_path("three_link").read_text().replace(
        "    steps: 3000", "    steps: 3000\n    initial_q: [0.0, 0.0]")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match="initial_q must have 3 entries"):
        load_arm_scenario(path)


def test_an_arm_whose_mass_matrix_is_not_positive_definite_is_refused(tmp_path):
    """The paper's link 2 has its added mass scaled by cos q2: ten times it outweighs the
    link at q2 = pi. A link with all its mass on its joint's axis moves nothing."""
    data = arm.description_to_dict(arm.paper_description())
    link2 = data["links"][1]
    link2["added_mass"] = [10.0 * v for v in link2["added_mass"]]
    link2["added_inertia"] = [10.0 * v for v in link2["added_inertia"]]
    path = write(tmp_path, data)
    with pytest.raises(ValueError, match=r"arm\.yaml: H\* .* not positive definite .*"
                                         r"links\[1\] is scaled by cos q_j"):
        load_description(str(path))
    point = {"name": "point", "links": [{"name": "l1", "mass": 1.0, "centroid": [0, 0, 0],
                                         "inertia": [0.0, 0.0, 0.0]}]}
    with pytest.raises(ValueError, match="not positive definite .* moves no mass"):
        load_description(str(write(tmp_path, point, "point.yaml")))
    data["links"][1] = arm.description_to_dict(arm.paper_description())["links"][1]
    assert load_description(str(write(tmp_path, data, "ok.yaml"))) == arm.paper_description()
