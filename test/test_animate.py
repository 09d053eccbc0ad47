"""uwarm animate: the frames of a bag's run, drawn where forward kinematics puts the arm.

Bags are made in this process (test/viz_bags.py); the drawn joints are read back from
the figure's artists and compared with Pinocchio on the bag's own /robot_description.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from PIL import Image
from viz_bags import pinocchio_points, write_run_bag

from uw_arm_sim import cli
from uw_arm_sim.viz import animation, scene

STEPS = 100
SCENARIOS = ("paper_case", "three_link", "alpha5")


@pytest.fixture(scope="module", params=SCENARIOS)
def run_bag(request, tmp_path_factory) -> tuple[str, Path, dict[str, np.ndarray]]:
    bag = tmp_path_factory.mktemp(request.param) / "run"
    return request.param, bag, write_run_bag(bag, request.param, STEPS)


@pytest.fixture(scope="module")
def paper_bag(tmp_path_factory) -> Path:
    bag = tmp_path_factory.mktemp("paper") / "run"
    write_run_bag(bag, "paper_case", STEPS)
    return bag


def test_drawn_joints_are_the_forward_kinematics_of_each_steps_joint_states(run_bag):
    name, bag, sim = run_bag
    run = animation.load_run(name, bag)
    anim = animation.Animation([run], animation.frame_times([run], fps=10.0, every=25))
    assert_allclose(anim.times, sim["t"][::25], rtol=0, atol=1e-12)
    urdf = str(run.arrays["robot_description"])
    panel = anim.panels[0]
    # the paper arm moves in a horizontal plane (x, y seen from above); the others
    # (a turret, then pitching links) leave any plane: 3D
    assert (panel.plane is None) == (name != "paper_case")
    for frame in range(len(anim.times)):
        anim.draw(frame)
        k = int(anim.steps[frame][0])
        assert k == 25 * frame
        expected = pinocchio_points(urdf, sim["q"][k])
        line = panel.joint_lines[0]
        drawn = np.array(line.get_data_3d()).T if panel.plane is None \
            else np.array(line.get_data()).T
        assert_allclose(drawn, panel.project(expected), rtol=0, atol=1e-9)
        if panel.plane is not None:  # seen from above: the drawn x, y are the world's
            assert_allclose(drawn, expected[:, :2], rtol=0, atol=1e-9)
        # the tracking error shown is that of the step's desired joints
        err = np.linalg.norm(scene.end_effector(sim["q"][k], run.arm)
                             - scene.end_effector(sim["qd"][k], run.arm))
        assert panel.texts[0].get_text() == f"{name}: error {1e3 * err:.2f} mm"


def test_the_ocean_is_read_from_the_recorded_parameter_events(run_bag):
    from viz_bags import simulate

    name, bag, _ = run_bag
    *_, ocean, _ = simulate(name, 1)
    assert animation.ocean_of_bag(bag) == ocean


def gif_frames(path: Path) -> int:
    with Image.open(path) as im:
        return im.n_frames


@pytest.mark.parametrize("options, frames", [
    (["--every", "10"], STEPS // 10 + 1),  # steps 0, 10, .., 100
    (["--speed", "0.05", "--fps", "20"], 41),  # 0.1 s at 2.5 ms a frame
])
def test_gif_has_one_frame_per_frame_time(paper_bag, tmp_path, options, frames, capsys):
    bag = paper_bag
    out = tmp_path / "a.gif"
    assert cli.main(["animate", str(bag), "--out", str(out), *options]) == 0
    assert gif_frames(out) == frames
    assert f"wrote {out}" in capsys.readouterr().out


def test_two_runs_side_by_side_and_overlaid_share_one_time_axis(tmp_path):
    a = tmp_path / "a"
    b = tmp_path / "b"
    write_run_bag(a, "paper_case", 40)
    write_run_bag(b, "paper_case", 80)  # runs longer: the frames go on to its end
    runs = [animation.load_run("a", a), animation.load_run("b", b)]
    times = animation.frame_times(runs, fps=10.0, every=20)
    assert_allclose(times, [0.0, 0.02, 0.04, 0.06, 0.08], rtol=0, atol=1e-12)
    side = animation.Animation(runs, times)
    over = animation.Animation(runs, times, overlay=True)
    assert len(side.panels) == 2 and len(over.panels) == 1
    assert side.steps[:, 0].tolist() == [0, 20, 40, 40, 40]  # a holds its last step
    assert side.steps[:, 1].tolist() == [0, 20, 40, 60, 80]
    out = tmp_path / "two.gif"
    assert cli.main(["animate", str(a), str(b), "--overlay", "--every", "20",
                     "--out", str(out)]) == 0
    assert gif_frames(out) == 5


def test_bad_options_are_one_line_errors(paper_bag, tmp_path, capsys):
    bag = paper_bag
    for options, words in ((["--out", str(tmp_path / "a.avi")], "expected a .gif or .mp4"),
                           (["--out", str(tmp_path / "a.gif"), "--speed", "0"],
                            "--speed must be > 0"),
                           (["--out", str(tmp_path / "a.gif"), "--every", "2", "--speed",
                             "1"], "not both")):
        assert cli.main(["animate", str(bag), *options]) == 1
        err = capsys.readouterr().err
        assert err.startswith("uwarm animate: error: ") and words in err, err


def test_mp4_needs_ffmpeg_and_says_so(paper_bag, tmp_path, capsys, monkeypatch):
    bag = paper_bag
    monkeypatch.setattr(animation.shutil, "which", lambda _: None)
    assert cli.main(["animate", str(bag), "--out", str(tmp_path / "a.mp4")]) == 1
    assert "needs ffmpeg, which is not on PATH" in capsys.readouterr().err
    assert not (tmp_path / "a.mp4").exists()


def test_a_damaged_bag_is_refused_as_plot_refuses_it(tmp_path, capsys):
    bag = tmp_path / "run"
    write_run_bag(bag, "paper_case", 200)
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    assert cli.main(["plot", str(bag), "--out", str(tmp_path / "fig")]) == 1
    plot_err = capsys.readouterr().err.removeprefix("uwarm plot: error: ")
    out = tmp_path / "a.gif"
    assert cli.main(["animate", str(bag), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err == f"uwarm animate: error: {plot_err}"
    assert not out.exists()
    assert cli.main(["animate", str(bag), "--out", str(out), "--allow-damaged",
                     "--every", "20"]) == 0
    assert out.is_file()
