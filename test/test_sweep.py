"""Sweeps (uw_arm_sim.experiment.sweep, uwarm sweep): points, metrics, schedulers, outputs."""
from __future__ import annotations

import csv
import io
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_controller import law
from uw_arm_sim import cli
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.experiment.sweep.parameters import PARAMETERS
from uw_arm_sim.experiment.sweep.report import write_csv
from uw_arm_sim.experiment.sweep.run import run_sweep
from uw_arm_sim.experiment.sweep.spec import ESTIMATES, SweepSpec, scenario_for
from uw_arm_sim.graph.progress import Progress
from uw_arm_sim.model import paper_arm

SMALL = SweepSpec(grid={"K": (6.0, 12.0)},
                        ranges={"current_speed": (0.0, 1.0), "drag_scale": (0.5, 2.0)},
                        samples=2, seed=3, steps=60, batch_size=3)


def _direct_rms(sc: Scenario) -> tuple[float, float]:
    """RMS and max over k = 0..N of |end effector(q_k) - end effector(qd_k)|, from simulate."""
    out = closed_loop.simulate(sc)
    err = paper_arm.end_effector(out["q"], sc.arm) - paper_arm.end_effector(out["qd"], sc.arm)
    norm = np.sqrt(np.sum(err**2, axis=-1))
    return float(np.sqrt(np.mean(norm**2))), float(np.max(norm))


def test_paper_values_give_the_paper_case() -> None:
    """Sweeping a parameter to its paper value changes nothing: the scenario is Scenario()."""
    paper = {"K": 10.0, "K_D": 50.0, "Gamma_scale": 1.0, "current_speed": 0.5,
             "current_direction": 0.0, "wave_amplitude": 0.5, "wave_length": 10.0,
             "added_mass_scale": 1.0, "drag_scale": 1.0}
    # Exact: the scales are 1.0 and the current (0.5 cos 0, 0.5 sin 0, 0) is exact; V_f is
    # fluid_speed_bound of the same numbers as the default's, the same numpy operations.
    assert scenario_for(paper, "adaptive_robust") == Scenario()
    assert scenario_for({"K": 10.0}, "baseline").controller == law.ControllerParams(
        mode="baseline")


def test_scenario_for_sets_each_parameter() -> None:
    """Each swept name lands where PARAMETERS says; V_f follows the sea (MODEL.md 5)."""
    sc = scenario_for({"K": 7.0, "K_D": 30.0, "Gamma_scale": 2.0, "current_speed": 0.8,
                             "current_direction": math.pi / 2, "wave_amplitude": 0.2,
                             "wave_length": 20.0, "added_mass_scale": 0.5,
                             "drag_scale": 3.0}, "adaptive", steps=5)
    assert sc.controller.K == (7.0, 7.0) and sc.controller.K_D == (30.0, 30.0)
    assert_allclose(sc.controller.Gamma, 2.0 * np.asarray(law.ControllerParams().Gamma),
                    rtol=1e-15)
    assert_allclose(sc.ocean.current, (0.0, 0.8, 0.0), rtol=0, atol=1e-15)
    assert (sc.ocean.wave_amplitude, sc.ocean.wave_length) == (0.2, 20.0)
    assert_allclose((sc.arm.m_ad1, sc.arm.m_ad2, sc.arm.I_ad1, sc.arm.I_ad2),
                    (1.0, 0.75, 0.05, 0.02), rtol=1e-15)
    assert_allclose((sc.arm.b1, sc.arm.b2), (3.51, 1.02), rtol=1e-15)
    assert sc.controller.mode == "adaptive" and sc.run.steps == 5
    # The controller's estimates start from the dry nominal model whatever the true arm.
    assert sc.controller.a_hat0 == law.ControllerParams().a_hat0  # kept, not recomputed
    from uw_ocean_env import ocean
    assert_allclose(sc.controller.fluid_speed_bound,
                    0.8 + ocean.wave_speed_amplitude(sc.ocean, -5.0), rtol=1e-15)
    with pytest.raises(ValueError, match="unknown"):
        scenario_for({"gain": 1.0}, "adaptive")


def test_points_grid_times_seeded_draws() -> None:
    """Grid values times `samples` draws in the ranges; the same seed gives the same points."""
    points = SMALL.points()
    assert len(points) == 2 * 2
    assert [p["K"] for p in points] == [6.0, 6.0, 12.0, 12.0]
    for p in points:
        assert 0.0 <= p["current_speed"] <= 1.0 and 0.5 <= p["drag_scale"] <= 2.0
    assert SweepSpec(**{**SMALL.__dict__}).points() == points
    other = SweepSpec(ranges=SMALL.ranges, grid=SMALL.grid, samples=2, seed=4)
    assert other.points() != points
    assert len({p["current_speed"] for p in points}) == 4  # distinct draws


def test_rows_equal_direct_runs() -> None:
    """Each row's RMS and max error and final estimates equal a direct closed_loop.simulate
    of its scenario, to 1e-12 (the batch changes nothing)."""
    rows = run_sweep(SMALL)
    points = SMALL.points()
    assert [r["run"] for r in rows] == list(range(2 * len(points)))
    for row in rows:
        point = points[row["run"] // 2]
        assert row["mode"] == SMALL.modes[row["run"] % 2]
        sc = scenario_for(point, row["mode"], steps=SMALL.steps)
        rms, worst = _direct_rms(sc)
        # Errors are O(1e-3) m; measured difference 2e-19 (a sum / n here, np.mean there).
        assert_allclose(row["rms_error_m"], rms, rtol=0, atol=1e-12)
        assert_allclose(row["max_error_m"], worst, rtol=0, atol=1e-12)
        final = closed_loop.simulate(sc)["a_hat"][-1]
        assert_allclose([row[f"a_hat_{n}"] for n in ESTIMATES], final, rtol=0, atol=1e-12)
        assert row["finite"]


def test_batch_size_does_not_change_the_numbers() -> None:
    """One run per batch and three per batch give the same table (to 1e-12; measured: equal)."""
    one = run_sweep(SweepSpec(**{**SMALL.__dict__, "batch_size": 1}))
    three = run_sweep(SMALL)
    for a, b in zip(one, three, strict=True):
        assert a["run"] == b["run"]
        assert_allclose(a["rms_error_m"], b["rms_error_m"], rtol=0, atol=1e-12)
        assert_allclose(a["a_hat_b1"], b["a_hat_b1"], rtol=0, atol=1e-12)


@pytest.mark.process
def test_local_and_dask_schedulers_write_the_same_table(tmp_path: Path) -> None:
    """The same sweep through the local scheduler and a dask LocalCluster: identical CSV."""
    local = run_sweep(SMALL, scheduler="local")
    dask_rows = run_sweep(SMALL, scheduler="dask", workers=2)
    a = write_csv(local, SMALL, tmp_path / "local.csv").read_bytes()
    b = write_csv(dask_rows, SMALL, tmp_path / "dask.csv").read_bytes()
    # Bits held equal on any machine: both schedulers run the same batches (sweep.run.batches)
    # through the same compiled batch loop on this machine, which calls no BLAS, so a
    # worker's process or thread count changes no operation or its order.
    assert a == b
    # repr floats: the table round-trips the numbers exactly.
    table = list(csv.DictReader(io.StringIO(a.decode())))
    assert [float(r["rms_error_m"]) for r in table] == [r["rms_error_m"] for r in local]


def test_adaptive_robust_beats_baseline_across_currents() -> None:
    """Over 1.5 s of the paper trajectory, at every current speed of a small grid, the
    adaptive-robust controller tracks better than the baseline (Fig. 3 holds beyond the
    paper's sea)."""
    spec = SweepSpec(grid={"current_speed": (0.0, 0.5, 1.0)}, steps=1500)
    rows = run_sweep(spec)
    by_mode = {m: [r["rms_error_m"] for r in rows if r["mode"] == m] for m in spec.modes}
    # Measured ratios 0.80, 0.80, 0.81 at 1.5 s (0.61 over the paper's 3 s).
    assert all(a < 0.9 * b for a, b in zip(by_mode["adaptive_robust"], by_mode["baseline"],
                                           strict=True))


def test_uwarm_sweep_with_yaml_spec_and_flags(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """uwarm sweep: YAML spec plus flags; writes the table and one PNG per swept parameter;
    no progress line when stderr is not a terminal."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("grid:\n  K: [8, 12]\nranges:\n  wave_amplitude: [0.0, 0.7]\n"
                    "samples: 2\nseed: 5\nsteps: 40\nmodes: [adaptive_robust, baseline]\n")
    out = tmp_path / "out"
    assert cli.main(["sweep", "--spec", str(spec), "--grid", "K_D=40,60", "--steps", "30",
                     "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "\r" not in captured.err
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 2 * 2 * 2 * 2  # K x K_D x samples x modes
    assert {r["K_D"] for r in rows} == {"40.0", "60.0"}
    for name in ("K", "K_D", "wave_amplitude"):
        png = out / f"rms_vs_{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "adaptive_robust" in captured.out and "baseline" in captured.out
    assert cli.main(["sweep", "--grid", "gain=1,2", "--out", str(out)]) == 1
    assert "unknown sweep parameters" in capsys.readouterr().err


def test_progress_is_one_line_on_a_terminal() -> None:
    """On a TTY the bar rewrites one line (\\r, no newline until closed); elsewhere silent."""
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty = Tty()
    bar = Progress(4, "sweep", stream=tty)
    for _ in range(4):
        bar.update()
    assert "\n" not in tty.getvalue() and tty.getvalue().count("\r") == 5
    assert "4/4 runs" in tty.getvalue().rsplit("\r", 1)[-1]
    bar.close()
    assert tty.getvalue().endswith("\n")
    quiet = io.StringIO()
    bar = Progress(4, "sweep", stream=quiet)
    bar.update(4)
    bar.close()
    assert quiet.getvalue() == ""  # a short sweep, not on a terminal: nothing


def test_a_long_sweep_shows_progress_off_a_terminal_too() -> None:
    """In a log or a pipe: one line every period, counting the runs of the batch in hand."""
    now = [0.0]
    log = io.StringIO()
    bar = Progress(512, "sweep", stream=log, period=10.0, clock=lambda: now[0])
    for t, part in ((4.0, 100.0), (11.0, 200.0), (15.0, 256.0)):
        now[0] = t
        bar.partial(part)
    now[0] = 22.0
    bar.update(256)
    lines = log.getvalue().splitlines()
    assert lines == ["sweep: 200/512 runs, 11.0 s, ~17 s left",
                     "sweep: 256/512 runs, 22.0 s, ~22 s left"], lines


def test_sweep_refuses_a_breaking_wave_with_the_ocean_nodes_reason(tmp_path, capsys) -> None:
    from uw_ocean_env import ocean

    with pytest.raises(ValueError) as refused:
        ocean.check_unbroken(ocean.OceanParams(wave_amplitude=1.0, wave_length=10.0))
    assert cli.main(["sweep", "--grid", "wave_amplitude=0.5,1.0", "--out",
                     str(tmp_path / "s")]) == 1
    err = capsys.readouterr().err
    assert f"sweep point 1 (wave_amplitude=1.0): {refused.value}" in err, err
    assert "array(" not in err and not (tmp_path / "s").exists()


def test_diverged_runs_are_counted_without_numpy_warnings(tmp_path, capsys) -> None:
    """Gamma 1e5 times the paper's makes the adaptive run overflow within 600 steps."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cli.main(["sweep", "--grid", "Gamma_scale=1,1e5", "--steps", "600",
                         "--no-plots", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = {r["mode"] + r["Gamma_scale"]: r for r in csv.DictReader(
        (tmp_path / "sweep.csv").open())}
    assert rows["adaptive_robust100000.0"]["diverged"] == "True"
    assert rows["adaptive_robust1.0"]["diverged"] == "False"
    line = next(x for x in out.splitlines() if x.startswith("adaptive_robust "))
    assert line.split()[1:4] == ["2", "1", "1"], line  # runs, finite, diverged


def test_sweep_help_lists_the_parameters(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    out = capsys.readouterr().out
    for name in PARAMETERS:
        assert f"\n  {name} " in out, name
