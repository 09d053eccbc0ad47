"""Described arms through the same node graph (issue 4, point 7).

The installed executables as processes on the test's domain, as run.sh starts them,
with a scenario that names an arm (``arm_description`` in its ``/**`` section): the
recorded run equals the one-process n-link reference (uw_arm_sim.experiment.arm_loop) to 1e-12,
every graph topic carries N + 1 messages and /plant/arm_description one, and the
figures and the table come from the bag alone. A bad arm file stops the plant with
the file and the field named; a controller for another arm does not command the plant.
"""
from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_controller import nlink
from uw_arm_sim import cli
from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment import arm_loop, figures
from uw_arm_sim.experiment.arm_scenario import arm_name_of, load_arm_scenario
from uw_arm_sim.experiment.scenario import node_sections
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import run_graph
from uw_arm_sim.harness.processes import interrupt, signal_group
from uw_arm_sim.model import linear_params, urdf
from uw_arm_sim.model.arm_files import description_from_yaml, description_yaml, load_description
from uw_arm_sim.model.sea import OceanParams
from uw_arm_sim.plant.model import DescribedPlant

LIB = Path(sys.prefix) / "lib" / "uw_arm"
CONFIG = Path(__file__).resolve().parent.parent / "config"
ARM_SCENARIOS = ("vertical_two_link", "three_link", "paper_arm", "four_link", "alpha5")
STEPS = 150

#: bag_arrays key -> arm_loop.simulate key
REFERENCE_KEYS = {"q": "q", "dq": "dq", "effort": "effort", "commands": "tau",
                  "estimates": "theta_hat", "actual": "actual", "qd": "qd", "dqd": "dqd",
                  "hydro_points": "points", "current": "current", "wave": "wave"}


def reference(name: str, mode: str, steps: int = STEPS) -> dict[str, np.ndarray]:
    sc = load_arm_scenario(CONFIG / f"{name}.yaml", mode=mode)
    return arm_loop.simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run,
                                                                             steps=steps)))


@pytest.mark.process
@pytest.mark.parametrize(("name", "mode"), [("three_link", "adaptive_robust"),
                                            ("vertical_two_link", "adaptive_robust"),
                                            ("vertical_two_link", "baseline"),
                                            ("alpha5", "adaptive_robust"),
                                            ("four_link", "adaptive_robust"),  # derived
                                            ("paper_arm", "true_model")])  # cos-scaled
def test_arm_graph_equals_the_n_link_reference(tmp_path, ros_env, name, mode):
    bag = tmp_path / mode
    run_graph(bag, mode, ros_env, STEPS, params=CONFIG / f"{name}.yaml", timeout=180.0)
    ref = reference(name, mode)
    desc = load_description(arm_name_of(CONFIG / f"{name}.yaml"))

    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    assert {t: counts.get(t) for t in topics.GRAPH_TOPICS} == dict.fromkeys(
        topics.GRAPH_TOPICS, STEPS + 1)
    assert counts[topics.ARM_DESCRIPTION] == 1
    assert counts[topics.ROBOT_DESCRIPTION] == 1

    run = bagio.bag_arrays(bag)
    # the arm as URDF: a URDF arm's own text, then what the plant adds
    assert str(run["robot_description"]) == urdf.robot_description(desc)
    assert_array_equal(run["t"], ref["t"])  # ns / 1e9 of the same integers: exact
    for key, ref_key in REFERENCE_KEYS.items():
        assert run[key].shape == ref[ref_key].shape, key
        assert_allclose(run[key], ref[ref_key], rtol=0, atol=1e-12, err_msg=key)
    n, p = desc.dof, DescribedPlant(desc)
    assert run["q"].shape == (STEPS + 1, n)
    assert run["hydro_points"].shape == (STEPS + 1, p.n_points, 3)
    assert tuple(run["estimate_names"]) == p.labels
    assert description_from_yaml(str(run["arm_description"])) == desc
    messages = bagio.read_bag(bag)
    for topic in (topics.JOINT_STATES, topics.DESIRED_JOINT_STATES):  # the arm's own names
        assert [list(m.name) for _, m in messages[topic][:1]] == [list(desc.joint_names)]
    assert list(run["joint_names"]) == list(desc.joint_names)
    if desc.source_urdf:  # a URDF's link names in the estimates' labels
        assert all(label.split(".")[0] in {link.name for link in desc.links} | set(
            desc.joint_names) for label in run["estimate_names"])
    (log_time, _), = messages[topics.ARM_DESCRIPTION]
    assert log_time == 0  # t_0: the first message of its topic

    # Figures and table from the bag alone: the end effector of the recorded arm.
    written = figures.figures({mode: bag}, tmp_path / "figs")
    assert [w.name for w in written] == ["fig3_tracking_error.png", "fig4_estimates.png"]
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _, err = figures.tracking_error(run)
    assert_allclose(err, np.linalg.norm(ref["ee"] - ref["ee_d"], axis=-1), rtol=0, atol=1e-12)
    lines = figures.summary_table({mode: bag}).splitlines()
    cells = lines[2].split()
    assert cells[:2] == [mode, str(STEPS + 1)]
    assert float(cells[2]) == pytest.approx(1e3 * np.sqrt(np.mean(err**2)), abs=1e-3)
    assert float(cells[3]) == pytest.approx(1e3 * err.max(), abs=1e-3)
    assert int(cells[4]) == len(p.labels)
    final = {line.split()[0]: line.split()[1:] for line in lines[6:]}
    assert list(final) == list(p.labels)
    assert [float(final[k][0]) for k in p.labels] == pytest.approx(ref["theta_hat"][-1],
                                                                   abs=1e-4)


@pytest.mark.process
def test_bad_arm_description_stops_the_plant_naming_the_file_and_the_field(tmp_path, launch):
    data = yaml.safe_load((CONFIG / "arms" / "vertical_two_link.yaml").read_text())
    data["links"][1]["mass"] = -5.0
    bad = tmp_path / "bad_arm.yaml"
    bad.write_text(yaml.safe_dump(data))
    for node in ("plant", "controller"):
        proc = launch(node, "-p", f"{node}:arm_description:={bad}", params=None,
                      stderr=subprocess.PIPE, text=True)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 2, err
        assert str(bad) in err and "links[1]" in err and "mass" in err, err
    proc = launch("plant", "-p", "plant:arm_description:=no_such_arm", params=None,
                  stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert "no arm 'no_such_arm'" in err and "three_link" in err, err


@pytest.mark.process
def test_a_controller_for_another_arm_does_not_command_the_plant(launch):
    params = CONFIG / "three_link.yaml"
    ocean = launch("ocean", params=params)
    controller = launch("controller", params=CONFIG / "vertical_two_link.yaml",
                        stderr=subprocess.PIPE, text=True)
    plant = launch("plant", "-p", "plant:start_timeout:=1.0", "-p", "plant:safe_duration:=0.1",
                   params=params)
    assert plant.wait(timeout=90) == 3  # EXIT_PEER_LOST: no command for step 0
    interrupt(ocean, timeout=60)
    signal_group(controller, signal.SIGINT)
    _, err = controller.communicate(timeout=60)
    assert "arm mismatch: the plant runs arm 'three_link' (3 joints), this controller arm " \
           "'vertical_two_link' (2 joints)" in err, err


# -- ROS-free: the scenarios, the description's round trip, plots of n-link bags ------------


@pytest.mark.parametrize("name", ARM_SCENARIOS)
def test_arm_scenarios_give_node_and_reference_the_same_law(context, name):
    from rclpy.parameter import Parameter

    from uw_arm_controller.node import ControllerNode

    path = CONFIG / f"{name}.yaml"
    assert arm_name_of(path) == node_sections(path)["**"]["arm_description"]
    sc = load_arm_scenario(path)
    ctrl = node_sections(path)["controller"]
    assert float(ctrl["fluid_speed_bound"]) > 0.0  # explicit: the node knows no ocean
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter("arm_description", value=arm_name_of(path)),
        *(Parameter(k, value=v) for k, v in ctrl.items())])
    try:
        expected = sc.controller
        assert expected is not None
        if not expected.q0:  # () and zeros give the same trajectory
            expected = dataclasses.replace(expected, q0=(0.0,) * sc.description.dof)
        # Exact: node and scenario both run nlink_controller on the file's numbers (V_f
        # among them) and a^(0) through linear_params.parameters: the same calls on the
        # same inputs in this process; a value taken from elsewhere would differ.
        p_count = len(arm_loop.structure(sc).names)
        if not expected.gamma_scale:  # () and ones give the same Gamma
            expected = dataclasses.replace(expected, gamma_scale=(1.0,) * p_count)
        if not expected.theta_min:  # () and infinite bounds: none
            expected = dataclasses.replace(expected, theta_min=(-np.inf,) * p_count,
                                           theta_max=(np.inf,) * p_count)
        assert node.params == expected
        assert node.description == sc.description
        assert_array_equal(node.a_hat, linear_params.parameters(
            np.zeros(sc.description.dof), sc.model, arm_loop.structure(sc), dry=True))
    finally:
        node.destroy_node()


@pytest.mark.parametrize("name", ["paper", "vertical_two_link", "three_link"])
def test_description_round_trips_through_its_topic_text(name):
    desc = load_description(name)
    assert description_from_yaml(description_yaml(desc)) == desc


def test_paper_arm_baseline_is_the_paper_baseline():
    """The paper's arm as a description under the dry-model law is the paper's baseline."""
    from uw_arm_sim.experiment.closed_loop import simulate
    from uw_arm_sim.experiment.scenario import load_scenario

    steps = 300
    nl = reference("paper_arm", "baseline", steps)
    sc = load_scenario(CONFIG / "paper_case.yaml", mode="baseline")
    paper = simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps)))
    assert_allclose(nl["q"], paper["q"], rtol=0, atol=1e-9)
    assert_allclose(nl["tau"], paper["tau"], rtol=0, atol=1e-8)


def test_uwarm_plot_draws_an_n_link_run(tmp_path, capsys):
    """A bag of a described arm written from the reference: `uwarm plot` reads it."""
    from test_bagio import T

    from uw_arm_sim.graph import convert

    name, steps = "three_link", 20
    ref = reference(name, "adaptive_robust", steps)
    desc = load_description(name)
    labels = DescribedPlant(desc).labels
    bag = tmp_path / "run"
    f64, time_cls = T["std_msgs/msg/Float64MultiArray"], T["builtin_interfaces/msg/Time"]
    names = list(topics.joint_names(desc.dof))
    with bagio.BagWriter(bag) as writer:
        for topic, msgtype in {**topics.GRAPH_TOPICS, **topics.LATCHED_TOPICS}.items():
            writer.add_topic(topic, msgtype, bagio.offered_qos(topic))
        writer.write_message(topics.ARM_DESCRIPTION, 0,
                             T["std_msgs/msg/String"](data=description_yaml(desc)))
        for k in range(steps + 1):
            ns = k * 1_000_000
            stamp = convert.stamp_from_ns(ns, time_cls)
            writer.write_message(topics.CLOCK, ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            for topic, pos, vel in ((topics.JOINT_STATES, "q", "dq"),
                                    (topics.DESIRED_JOINT_STATES, "qd", "dqd")):
                msg = T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""), name=names,
                    position=ref[pos][k], velocity=ref[vel][k],
                    effort=ref["effort"][k] if topic == topics.JOINT_STATES else np.zeros(0))
                writer.write_message(topic, ns, msg)
            for topic, key in ((topics.ESTIMATES, "theta_hat"),
                               (topics.ACTUAL_PARAMETERS, "actual")):
                writer.write_message(topic, ns, convert.multiarray_from_vector(
                    ref[key][k], convert.label(labels), f64))
            writer.write_message(topics.EFFORT_COMMANDS, ns, convert.multiarray_from_vector(
                ref["tau"][k], convert.effort_label(desc.dof), f64))
            for topic, key in ((topics.HYDRO_POINTS, "points"), (topics.OCEAN_CURRENT, "current"),
                               (topics.OCEAN_WAVE_VELOCITY, "wave")):
                writer.write_message(topic, ns, convert.multiarray_from_points(ref[key][k], f64))
    run = bagio.bag_arrays(bag)
    for key, ref_key in REFERENCE_KEYS.items():
        assert_array_equal(run[key], ref[ref_key], err_msg=key)
    out = tmp_path / "figs"
    assert cli.main(["plot", str(bag), str(bag), "--label", "a", "b", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert sorted(p.name for p in out.glob("*.png")) == ["fig3_tracking_error.png",
                                                         "fig4_estimates.png"]
    assert f"{len(labels)}" in printed.splitlines()[4]
    assert printed.splitlines()[-1].split()[0] == labels[-1]


def test_n_link_plant_refuses_inputs_for_another_arm_and_keeps_stepping(context):
    """The plant's checks are for its n joints and P hydro points (here 3 and 15)."""
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray
    from test_bad_input import points, started_plant, vector

    from uw_arm_sim.graph import convert

    h = started_plant(context, Parameter("arm_description", value="three_link"))
    plant = h.node
    try:
        assert list(h.outputs[0].name) == ["joint1", "joint2", "joint3"]
        assert plant.points.shape == (15, 3)
        effort = h.publisher(topics.EFFORT_COMMANDS, Float64MultiArray)
        effort.publish(vector([0.5, -0.5]))  # the paper's two joints
        h.spin_until(lambda: h.errors_about(topics.EFFORT_COMMANDS))
        assert "joint1,joint2,joint3" in h.errors_about(topics.EFFORT_COMMANDS)[0]
        # Each topic's errors are throttled on their own: however long the period, an
        # error about another topic is logged.
        plant.input_error.period_s = 3600.0
        current = h.publisher(topics.OCEAN_CURRENT, Float64MultiArray)
        current.publish(points([[0.5, 0, 0], [0.5, 0, 0]]))
        h.spin_until(lambda: h.errors_about(topics.OCEAN_CURRENT))
        assert "expected 15 points" in h.errors_about(topics.OCEAN_CURRENT)[0]
        assert plant.k == 0
        effort.publish(vector([0.5, -0.5, 0.2], convert.effort_label(3)))
        for topic in (topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY):
            h.publisher(topic, Float64MultiArray).publish(points(np.full((15, 3), 0.1)))
        h.spin_until(lambda: plant.k == 1)
        assert plant.effort.tolist() == [0.5, -0.5, 0.2]
        assert np.all(np.isfinite(plant.x)) and np.any(plant.x[3:] != 0.0)
    finally:
        h.close()


def test_n_link_gains_change_live_and_bad_ones_are_refused(context):
    from rclpy.parameter import Parameter

    from uw_arm_controller.node import ControllerNode

    node = ControllerNode(context=context, parameter_overrides=[
        Parameter("arm_description", value="three_link")])
    try:
        # no gains given: the law's defaults, derived for the arm and the step
        derived = nlink.nlink_controller({}, load_description("three_link"), OceanParams())
        # Exact: the node derives them by the same call on the same arm, ocean and step
        assert node.params.K_D == derived.K_D and node.params.eps == derived.eps
        (ok,) = node.set_parameters([Parameter("K_D", value=[20.0, 10.0, 3.0])])
        assert ok.successful and node.params.K_D == (20.0, 10.0, 3.0)
        for param, words in ((Parameter("K_D", value=[20.0, 10.0]), "K_D must have 3 entries"),
                             (Parameter("gamma_drag", value=-1.0), "gamma_drag"),
                             (Parameter("mode", value="psychic"), "mode")):
            (bad,) = node.set_parameters([param])
            assert not bad.successful and words in bad.reason, bad.reason
            assert node.params.K_D == (20.0, 10.0, 3.0) and node.params.mode == "adaptive_robust"
    finally:
        node.destroy_node()
