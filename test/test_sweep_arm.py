"""Sweeps of a described arm's scenario: the n-link loop per run, the arm's estimates."""
from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim import cli
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario, stack_arm_scenarios
from uw_arm_sim.experiment.scenario import load_scenario
from uw_arm_sim.experiment.sweep.run import batches, run_sweep
from uw_arm_sim.experiment.sweep.spec import SweepSpec, arm_scenario_for, estimate_names
from uw_arm_sim.model import linear_params
from uw_arm_sim.model.arm_files import speed_bound

CONFIG = Path(__file__).resolve().parent.parent / "config"


def test_a_sweep_at_the_scenarios_own_sea_is_the_scenarios_run() -> None:
    """current_speed = the scenario's 0.5 m/s along x changes nothing: each row is
    arm_loop.simulate of the scenario, number for number."""
    base = load_arm_scenario(CONFIG / "vertical_two_link.yaml")
    spec = SweepSpec(grid={"current_speed": (0.5,)}, steps=300,
                           scenario=str(CONFIG / "vertical_two_link.yaml"))
    rows = run_sweep(spec)
    names = estimate_names(base)
    assert len(names) == 16
    for row, mode in zip(rows, spec.modes, strict=True):
        sc = arm_scenario_for({"current_speed": 0.5}, mode, base, steps=300)
        assert sc.ocean == base.ocean  # 0.5 (cos 0, sin 0, 0): exact on any machine
        # V_f derived again from the sea against the scenario file's decimal of it: the
        # waves' cosh/sinh round apart by an ulp from one libm or CPU to another.
        assert_allclose(sc.controller.fluid_speed_bound, base.controller.fluid_speed_bound,
                        rtol=1e-14)
        out = arm_loop.simulate(sc)
        sq = np.sum((out["ee"] - out["ee_d"]) ** 2, axis=-1)
        assert row["mode"] == mode and row["finite"]
        # A batch of one against the unbatched loop: the last bits of BLAS may differ.
        assert_allclose(row["rms_error_m"], np.sqrt(np.mean(sq)), rtol=1e-12)
        assert_allclose(row["max_error_m"], np.sqrt(sq.max()), rtol=1e-12)
        assert_allclose([row[f"a_hat_{n}"] for n in names], out["theta_hat"][-1],
                        rtol=1e-12, atol=1e-12)
    assert rows[0]["rms_error_m"] < rows[1]["rms_error_m"]  # adaptive_robust, baseline


def test_runs_stepped_together_equal_runs_stepped_alone() -> None:
    """8 runs of the three-link arm, differing in gain, current and true drag (two true
    arms of one geometry, stepped together): each row is its own run of
    arm_loop.simulate."""
    base = load_arm_scenario(CONFIG / "three_link.yaml")
    spec = SweepSpec(grid={"K": (5.0, 10.0), "current_speed": (0.0, 1.0),
                                 "drag_scale": (0.5, 1.0)}, steps=100,
                           modes=("adaptive_robust",), scenario=str(CONFIG / "three_link.yaml"))
    assert len(batches(spec)) == 1
    rows = run_sweep(spec)
    names = estimate_names(base)
    rms = set()
    for row, point in zip(rows, spec.points(), strict=True):
        out = arm_loop.simulate(arm_scenario_for(point, "adaptive_robust", base, 100))
        sq = np.sum((out["ee"] - out["ee_d"]) ** 2, axis=-1)
        assert_allclose(row["rms_error_m"], np.sqrt(np.mean(sq)), rtol=1e-12)
        assert_allclose(row["final_error_m"], np.sqrt(sq[-1]), rtol=1e-12)
        assert_allclose([row[f"a_hat_{n}"] for n in names], out["theta_hat"][-1],
                        rtol=1e-12, atol=1e-12)
        assert_allclose([row[f"actual_{n}"] for n in names], out["actual"][-1],
                        rtol=1e-12, atol=1e-12)
        rms.add(row["rms_error_m"])
    assert len(rms) == 8  # every point ran its own parameters


def test_a_batch_must_share_the_arms_geometry() -> None:
    """Runs whose true arms differ in added mass and drag are one batch (each copy steps
    its own true arm); an arm of another geometry is refused."""
    base = load_arm_scenario(CONFIG / "three_link.yaml")
    other = arm_scenario_for({"drag_scale": 2.0, "added_mass_scale": 0.5},
                                   base.controller.mode, base)
    stacked = stack_arm_scenarios([base, other])
    assert stacked.true_arms == (base.description, other.description)
    assert stacked.description == base.description
    assert stack_arm_scenarios([base, base]).true_arms == ()
    links = list(base.description.links)
    links[0] = dataclasses.replace(links[0], mass=links[0].mass + 1.0)
    heavier = dataclasses.replace(base, description=dataclasses.replace(
        base.description, links=tuple(links)))
    with pytest.raises(ValueError, match="share the arm description"):
        stack_arm_scenarios([base, heavier])


def test_arm_scenario_for_changes_the_true_arm_and_the_gains_not_the_laws_model() -> None:
    base = load_arm_scenario(CONFIG / "three_link.yaml")
    point = {"K": 7.0, "K_D": 30.0, "Gamma_scale": 2.0, "added_mass_scale": 1.5,
             "drag_scale": 0.5, "current_speed": 1.0, "current_direction": np.pi / 2}
    sc = arm_scenario_for(point, "adaptive", base, steps=10)
    assert sc.controller.K == (7.0,) * 3 and sc.controller.K_D == (30.0,) * 3
    assert sc.controller.mode == "adaptive" and sc.run.steps == 10
    # The scales below are compared exactly: each is the one IEEE multiplication the code
    # makes too, correctly rounded on any machine.
    assert sc.controller.gamma_drag == 2.0 * base.controller.gamma_drag
    assert sc.ocean.current == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)
    assert_allclose(sc.controller.fluid_speed_bound, speed_bound(sc.description, sc.ocean),
                    rtol=1e-14)
    assert sc.controller.fluid_speed_bound > base.controller.fluid_speed_bound
    for new, old in zip(sc.description.links, base.description.links, strict=True):
        assert new.added_mass == tuple(1.5 * v for v in old.added_mass)
        assert new.added_inertia == tuple(1.5 * v for v in old.added_inertia)
        assert new.drag == 0.5 * old.drag and new.mass == old.mass
    # The law sees the geometry: the same base parameters and the same dry start. Exact:
    # the regressor's structure and the dry parameters read only the geometry and the rigid
    # links, bit for bit the same in both models, through the same operations (the same
    # QR, the same fold); one that read the added mass or the drag would differ.
    st_new, st_old = linear_params.structure(sc.model), linear_params.structure(base.model)
    assert st_new.names == st_old.names
    assert_array_equal(st_new.fold, st_old.fold)
    q = np.zeros(3)
    assert_array_equal(linear_params.parameters(q, sc.model, st_new, dry=True),
                       linear_params.parameters(q, base.model, st_old, dry=True))
    assert not np.array_equal(linear_params.parameters(q, sc.model, st_new),
                              linear_params.parameters(q, base.model, st_old))


def test_uwarm_sweep_of_a_three_link_arm_writes_its_estimates(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert cli.main(["sweep", "--scenario", "three_link", "--grid", "K=5,10", "--steps", "20",
                     "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "sweep of arm 'three_link': 4 runs" in captured.err
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    names = estimate_names(load_arm_scenario(CONFIG / "three_link.yaml"))
    assert len(rows) == 4 and {r["K"] for r in rows} == {"5.0", "10.0"}
    assert [c for c in rows[0] if c.startswith("a_hat_")] == [f"a_hat_{n}" for n in names]
    assert all(r["finite"] == "True" for r in rows)
    assert (out / "rms_vs_K.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_paper_scenario_loader_refuses_an_arm_scenario() -> None:
    """Read as the paper case, an arm's file would run the wrong arm: refused, by name."""
    with pytest.raises(ValueError, match="arm_description 'three_link'"):
        load_scenario(CONFIG / "three_link.yaml")


def test_a_true_model_sweep_holds_each_runs_own_true_arm() -> None:
    """mode true_model over the true drag: each run's estimates are its own true arm's
    actual parameters (not the scenario's), and the paper case refuses the mode."""
    base = load_arm_scenario(CONFIG / "vertical_two_link.yaml")
    spec = SweepSpec(grid={"drag_scale": (0.5, 2.0)}, steps=50, modes=("true_model",),
                           scenario=str(CONFIG / "vertical_two_link.yaml"))
    rows = run_sweep(spec)
    names = estimate_names(base)
    for row in rows:
        assert row["finite"]
        assert_allclose([row[f"a_hat_{n}"] for n in names],
                        [row[f"actual_{n}"] for n in names], rtol=1e-12, atol=1e-15)
    drag = [row["a_hat_link2.b"] for row in rows]  # 0.5 and 2 times the described b
    assert_allclose(drag[1], 4.0 * drag[0], rtol=1e-12)
    with pytest.raises(ValueError, match="true_model.*described arm"):
        batches(SweepSpec(grid={"K": (5.0,)}, modes=("true_model",)))
