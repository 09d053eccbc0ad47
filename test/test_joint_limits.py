"""A URDF's own names and limits (uw_arm_sim.model.urdf, uw_arm_sim.model.limits).

The robot of test/urdf_arms.py (names with underscores and digits, a fixed joint inside
the chain, continuous joints, every kind of limit): its names and limits are read; the
URDF the plant publishes is the user's text unchanged with the plant's additions apart,
and Pinocchio reads back the input's chain, placements, inertias and limits from it; an
arm file's names and limits go out to URDF and back. Effort limits saturate the applied
torque and hold the estimates; a trajectory beyond a limit is refused naming the joint,
the limit and the value; the joint stops keep q within its limits; a run that crosses a
velocity limit is reported.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import urdf_arms
import yaml
from numpy.testing import assert_allclose

from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.model import arm, arm_files, limits, urdf
from uw_arm_sim.model.describe import arm_table
from uw_arm_sim.plant.model import DescribedPlant

REPO = Path(__file__).resolve().parent.parent
TOL = 1e-12


def robot_text() -> str:
    return urdf_arms.urdf_text("robot5", urdf_arms.ROBOT_ROOT, urdf_arms.ROBOT_JOINTS)


def robot_files(tmp_path: Path, **hydro_extra) -> Path:
    """The robot's URDF and its hydrodynamics file on disk; the hydrodynamics file."""
    (tmp_path / "robot5.urdf").write_text(robot_text())
    hydro = {"urdf": "robot5.urdf", **urdf_arms.hydro(urdf_arms.ROBOT_JOINTS), **hydro_extra}
    path = tmp_path / "robot5.yaml"
    path.write_text(yaml.safe_dump(hydro))
    return path


def test_the_urdfs_names_and_limits_are_read():
    desc = urdf.description_from_urdf(robot_text(), urdf_arms.hydro(urdf_arms.ROBOT_JOINTS))
    moving = [j for j in urdf_arms.ROBOT_JOINTS if j.kind != "fixed"]
    assert desc.joint_names == tuple(j.name for j in moving)
    assert tuple(link.name for link in desc.links) == urdf_arms.MOVING
    for link, joint in zip(desc.links, moving, strict=True):
        lim = joint.limit
        assert link.position_limits == ((lim["lower"], lim["upper"])
                                        if joint.kind == "revolute" else None)
        assert (link.velocity_limit, link.effort_limit) == (lim["velocity"], lim["effort"])
    labels = DescribedPlant(desc).labels  # the estimates by the URDF's link and joint names
    assert "turret_link_1.M00" in labels and "hand_5.b" in labels
    assert "turret_yaw_1.fc" in labels and "wrist_roll_5.fv" in labels


def test_the_published_urdf_is_the_users_with_the_plants_additions_apart():
    text = robot_text()
    desc = urdf.description_from_urdf(text, urdf_arms.hydro(urdf_arms.ROBOT_JOINTS))
    published = urdf.robot_description(desc)
    end = text.rindex("</robot>")
    assert published.startswith(text[:end]) and published.endswith(text[end:])
    added = published[end:-len(text) + end]
    assert "added by the uw_arm plant" in added
    assert all(name in added for name in (urdf.ADDED_BASE_JOINT, urdf.ADDED_TIP))
    # Pinocchio reads back the input's chain, placements, inertias and limits; the root
    # now hangs from the world at the base pose
    given, back = pin.buildModelFromXML(text), pin.buildModelFromXML(published)
    assert list(back.names) == list(given.names)
    assert list(back.parents) == list(given.parents)
    base = pin.SE3(pin.rpy.rpyToMatrix(np.array(desc.base_rpy)), np.array(desc.base))
    for j in range(1, given.njoints):
        want = base * given.jointPlacements[j] if j == 1 else given.jointPlacements[j]
        assert_allclose(back.jointPlacements[j].homogeneous, want.homogeneous, atol=TOL)
        assert_allclose(back.inertias[j].matrix(), given.inertias[j].matrix(), atol=TOL)
    for key in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit"):
        assert_allclose(getattr(back, key), getattr(given, key), atol=0)
    tip = back.frames[back.getFrameId(urdf.ADDED_TIP)]
    data = back.createData()
    q = pin.randomConfiguration(back)
    pin.framesForwardKinematics(back, data, q)
    from uw_arm_sim.model import dynamics

    angles = np.array([math.atan2(q[back.joints[j].idx_q + 1], q[back.joints[j].idx_q])
                       if back.joints[j].nq == 2 else q[back.joints[j].idx_q]
                       for j in range(1, back.njoints)])
    assert_allclose(data.oMf[back.getFrameId(tip.name)].translation,
                    dynamics.end_effector(angles, arm.model_from_description(desc)), atol=TOL)


def test_an_arm_files_names_and_limits_go_out_to_urdf_and_back():
    desc = arm_files.load_description("three_link")
    named = dataclasses.replace(desc, links=(
        dataclasses.replace(desc.links[0], joint="turret_yaw", velocity_limit=1.5,
                            effort_limit=20.0),
        dataclasses.replace(desc.links[1], joint="shoulder_2", position_limits=(-1.0, 1.5)),
        dataclasses.replace(desc.links[2], joint="elbow_3", position_limits=(-2.0, 2.0),
                            velocity_limit=3.0, effort_limit=8.0)))
    text = urdf.description_urdf(named)
    back = urdf.description_from_urdf(text, {"links": {
        link.name: {"length": link.length} for link in named.links}})
    assert back.joint_names == ("turret_yaw", "shoulder_2", "elbow_3")
    for got, want in zip(back.links, named.links, strict=True):
        # written as decimals and read back: the same numbers
        assert_allclose([v for v in (got.velocity_limit, got.effort_limit) if v is not None],
                        [v for v in (want.velocity_limit, want.effort_limit) if v is not None],
                        rtol=0, atol=0)
        assert (got.position_limits is None) == (want.position_limits is None)
        if want.position_limits is not None:
            assert_allclose(got.position_limits, want.position_limits, rtol=0, atol=0)
    # the arm file's own default names: today's joint1..jointn
    assert desc.joint_names == ("joint1", "joint2", "joint3")
    assert "joint" not in arm.description_to_dict(desc)["links"][0]


def test_an_arm_file_refuses_a_repeated_or_bad_joint_name():
    desc = arm_files.load_description("vertical_two_link")
    with pytest.raises(ValueError, match=r"joint names \['a'\] are given to more than one"):
        dataclasses.replace(desc, links=tuple(dataclasses.replace(link, joint="a")
                                              for link in desc.links))
    with pytest.raises(ValueError, match="joint name 'a b'"):
        dataclasses.replace(desc, links=(dataclasses.replace(desc.links[0], joint="a b"),
                                         desc.links[1]))
    with pytest.raises(ValueError, match=r"position_limits must be \[lower, upper\]"):
        arm.Link(position_limits=(1.0, -1.0))


def test_effort_limits_saturate_and_hold_the_estimates():
    bounds = np.array([1.0, np.inf, 2.0])
    tau = np.array([[3.0, 50.0, -1.0], [0.5, -7.0, -2.5], [0.2, 0.3, 0.4]])
    theta, theta_next = np.zeros((3, 2)), np.ones((3, 2))
    applied, held = limits.hold_when_saturated(tau, theta, theta_next, bounds)
    assert_allclose(applied, [[1.0, 50.0, -1.0], [0.5, -7.0, -2.0], [0.2, 0.3, 0.4]],
                    rtol=0, atol=0)
    # the held rows are theta itself (a copy of its values, not a computation)
    assert_allclose(held, [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]], rtol=0, atol=0)
    same = np.array([1.0, 2.0])
    assert limits.saturate(same, None) is same  # an arm without limits: untouched


def test_a_run_with_effort_limits_applies_them_and_adapts_only_unsaturated():
    sc = load_arm_scenario(REPO / "config" / "three_link.yaml")
    capped = dataclasses.replace(sc.description, links=tuple(
        dataclasses.replace(link, effort_limit=12.0) for link in sc.description.links))
    sc = dataclasses.replace(sc, description=capped,
                             run=dataclasses.replace(sc.run, steps=200))
    out = arm_loop.simulate(sc)
    assert np.max(np.abs(out["tau"])) <= 12.0
    saturated = np.any(np.abs(out["tau"][:-1]) >= 12.0, axis=-1)
    assert saturated.any() and not saturated.all()
    step = np.abs(np.diff(out["theta_hat"], axis=0)).max(axis=-1)
    assert np.all(step[saturated] == 0.0)  # held: theta^_{k+1} is theta^_k's own values
    assert np.any(step[~saturated] > 0.0)


@pytest.mark.parametrize(("amplitude", "omega", "words"), [
    ([0.0, 1.0, 0.0, 0.0, 0.0], 0.5, "joint 'shoulder_2': desired position reaches 2 rad, "
                                     "above its upper limit 1.2 rad"),
    ([0.0, -0.8, 0.0, 0.0, 0.0], 0.5, "joint 'shoulder_2': desired position reaches -1.6 rad, "
                                      "below its lower limit -1.5 rad"),
    ([0.0, 0.0, 0.0, 0.0, 1.2], 3.0, "joint 'wrist_roll_5': desired speed reaches 3.6 rad/s "
                                     "(amplitude 1.2 rad x omega 3 rad/s), above its velocity "
                                     "limit 3 rad/s"),
])
def test_a_trajectory_beyond_a_limit_is_refused_at_start(tmp_path, amplitude, omega, words):
    hydro = robot_files(tmp_path)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"arm_description": str(hydro)}},
        "controller": {"ros__parameters": {"amplitude": amplitude, "omega": omega}}}))
    with pytest.raises(ValueError, match="^trajectory: .*" + words.replace("(", r"\(")
                       .replace(")", r"\)").replace(".", r"\.")):
        load_arm_scenario(scenario)


def test_a_trajectory_beyond_a_limit_is_refused_by_the_controller_node(context, tmp_path):
    from rclpy.parameter import Parameter

    from uw_arm_controller.node import ControllerNode

    hydro = robot_files(tmp_path)
    with pytest.raises(ValueError, match="joint 'wrist_roll_5': desired speed reaches"):
        ControllerNode(context=context, parameter_overrides=[
            Parameter("arm_description", value=str(hydro)),
            Parameter("amplitude", value=[0.1, 0.1, 0.1, 0.1, 1.2]),
            Parameter("omega", value=3.0)])


def test_joint_stops_keep_the_joints_within_their_limits(tmp_path):
    desc = arm_files.load_description(str(robot_files(tmp_path, joint_stops=True)))
    plant = DescribedPlant(desc)
    free = DescribedPlant(dataclasses.replace(desc, joint_stops=False))
    lower, upper = limits.position_bounds(desc)
    x_free = x_stopped = np.zeros(2 * desc.dof)
    tau = np.array([0.0, 30.0, -20.0, 8.0, 0.0])  # drive the joints into their stops
    u = np.zeros((plant.n_points, 3))
    for _ in range(600):
        x_stopped = plant.step(x_stopped, plant.applied_torque(tau), u, 1e-3)
        x_free = free.step(x_free, free.applied_torque(tau), u, 1e-3)
    q = x_stopped[:desc.dof]
    assert np.all(q >= lower) and np.all(q <= upper)
    assert np.any(q == upper) or np.any(q == lower)  # on a stop, put there by the clip
    assert np.any((x_free[:desc.dof] > upper) | (x_free[:desc.dof] < lower))


def test_a_velocity_limit_crossed_is_reported_naming_joint_time_and_excess():
    desc = urdf.description_from_urdf(robot_text(), urdf_arms.hydro(urdf_arms.ROBOT_JOINTS))
    watch = limits.VelocityWatch.of(desc)
    assert watch is not None
    for k, speed in enumerate([1.0, 3.5, 4.28, 2.0]):
        watch.update(0.1 * k, np.array([0.0, 0.0, 0.0, 0.0, speed]))
    assert watch.report() == ["joint 'wrist_roll_5' crossed its velocity limit 3 rad/s: first "
                              "at t = 0.100 s, by up to 1.28 rad/s (at t = 0.200 s)"]


def test_describe_lists_each_links_segment_and_sources(tmp_path):
    table = arm_table(str(robot_files(tmp_path)))
    lines = table.splitlines()
    assert lines[0].startswith("arm 'robot5' (") and "5 joints, strip model, 20 hydro" in lines[0]
    segment_rows = [line.split() for line in lines if line.split()[:1] == ["segment"]
                    or " segment " in line]
    assert len(segment_rows) == 5
    assert "URDF (to joint 'shoulder_2')" in table
    assert "URDF (to the farthest fixed frame)" in table
    assert any("added_inertia" in line and "given" in line for line in lines)
    assert any("drag_point" in line and "default" in line for line in lines)
    assert lines[-1].startswith("V_f ")


def test_the_plant_logs_the_arm_as_it_runs_it(context, monkeypatch, tmp_path):
    from rclpy.parameter import Parameter

    from uw_arm_sim.plant.node import PlantNode

    said: list[str] = []
    import rclpy.impl.rcutils_logger as rcutils_logger

    monkeypatch.setattr(rcutils_logger.RcutilsLogger, "info",
                        lambda self, text, **_: said.append(text))
    hydro = robot_files(tmp_path)
    plant = PlantNode(context=context, parameter_overrides=[
        Parameter("arm_description", value=str(hydro)), Parameter("joint_stops", value=True)])
    plant.destroy_node()
    table = [text for text in said if text.startswith("the arm as the plant runs it:")]
    assert len(table) == 1
    assert table[0].splitlines()[1:] == arm_table(str(hydro), joint_stops=True).splitlines()
    assert "joint stops on" in table[0]


def test_an_arm_file_may_not_carry_a_recorded_urdf(tmp_path):
    data = arm.description_to_dict(arm_files.load_description("alpha5"))
    assert "source_urdf" in data  # what /plant/arm_description carries of a URDF arm
    path = tmp_path / "copy.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="source_urdf is what the plant records"):
        arm_files.load_description(str(path))


@pytest.mark.parametrize("arm_name", ["", "three_link"])
def test_joint_stops_without_position_limits_are_refused(context, arm_name):
    from rclpy.parameter import Parameter

    from uw_arm_sim.plant.node import PlantNode

    with pytest.raises(ValueError, match="joint_stops: .* has no joint with position limits"):
        PlantNode(context=context, parameter_overrides=[
            Parameter("arm_description", value=arm_name), Parameter("joint_stops", value=True)])
