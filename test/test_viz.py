"""The viz node's markers, recorded to a bag, are where Pinocchio puts the arm.

The node runs in this process on a private context and is fed, step by step, the
serialized messages of a bag made in this process (test/viz_bags.py), as its readers
take them from the graph; what it would publish is written to a bag under /viz/markers,
read back, and its joints and links compared with Pinocchio on the bag's
/robot_description at 1e-9 m.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rcl_interfaces.msg import ParameterEvent
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from viz_bags import pinocchio_configuration, pinocchio_points, simulate, write_run_bag

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.viz import markers, scene
from uw_arm_sim.viz.node import VizNode, marker_array

STEPS = 60
SAMPLED = (0, 17, 31, 60)
FED = (topics.JOINT_STATES,)  # the only per-step topic the viz node reads


def raw_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([bag], default_typestore=bagio.TYPESTORE) as reader:
        for conn, ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((ns, bytes(raw)))
    return out


def pinocchio_frames(urdf_text: str, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(translation, rotation) of each joint's frame in the world, by Pinocchio."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    pin.forwardKinematics(model, data, pinocchio_configuration(model, q))
    return [(data.oMi[j].translation.copy(), data.oMi[j].rotation.copy())
            for j in range(1, model.njoints)]


def rotate(quaternion: np.ndarray, v: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.mark.parametrize("scenario", ["paper_case", "three_link", "alpha5"])
def test_recorded_markers_are_the_arm_pinocchio_puts_at_each_step(scenario, tmp_path,
                                                                  context):
    sim = write_run_bag(tmp_path / "run", scenario, STEPS)
    source = raw_messages(tmp_path / "run")
    urdf = deserialize_message(source[topics.ROBOT_DESCRIPTION][0][1], String).data
    node = VizNode(context=context)
    try:
        for _, raw in source.get(topics.ARM_DESCRIPTION, []):
            node.on_description(deserialize_message(raw, String))
        for _, raw in source["/parameter_events"]:
            node.on_event(deserialize_message(raw, ParameterEvent))
        with bagio.BagWriter(tmp_path / "viz") as out:
            out.add_topic(topics.VIZ_MARKERS, topics.VIZ_TOPICS[topics.VIZ_MARKERS])
            for k in SAMPLED:
                for topic in FED:
                    node._keep(topic)(source[topic][k][1])
                specs, stamp = node.scene_now()
                ns = convert.ns_from_stamp(stamp)
                assert ns == source[topics.JOINT_STATES][k][0]
                out.write(topics.VIZ_MARKERS, ns, serialize_message(marker_array(specs, stamp)))
    finally:
        node.destroy_node()
    recorded = bagio.read_bag(tmp_path / "viz")[topics.VIZ_MARKERS]
    assert [ns for ns, _ in recorded] == [source[topics.JOINT_STATES][k][0] for k in SAMPLED]
    arm = scene.run_arm({"arm_description": str(bagio.bag_arrays(tmp_path / "run")
                                                .get("arm_description", ""))}
                        if scenario != "paper_case" else {})
    for k, (_, msg) in zip(SAMPLED, recorded, strict=True):
        frames = pinocchio_frames(urdf, sim["q"][k])
        by_ns = {}
        for m in msg.markers:
            assert m.header.frame_id == "world"
            by_ns.setdefault(m.ns, []).append(m)
        (joints,) = by_ns["joints"]
        drawn = np.array([[p.x, p.y, p.z] for p in joints.points])
        link = arm.model.description.links
        tip = frames[-1][0] + frames[-1][1] @ (link[-1].length * np.asarray(link[-1].segment))
        assert_allclose(drawn, [*[t for t, _ in frames], tip], rtol=0, atol=1e-9)
        assert len(by_ns["links"]) == arm.model.dof
        for m, (t, r), spec in zip(by_ns["links"], frames, link, strict=True):
            end = t + r @ (spec.length * np.asarray(spec.segment))
            centre = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            o = m.pose.orientation
            along = rotate(np.array([o.x, o.y, o.z, o.w]), np.array([0.0, 0.0, m.scale.z]))
            assert_allclose(centre - 0.5 * along, t, rtol=0, atol=1e-9)
            assert_allclose(centre + 0.5 * along, end, rtol=0, atol=1e-9)
            assert_allclose([m.scale.x, m.scale.y], [2 * spec.radius] * 2, rtol=0, atol=0)
        # the water arrows start at the hydro points and run along current + wave
        arrows = by_ns["water"]
        assert len(arrows) == sim["points"][k].shape[0]
        for m, p, v in zip(arrows, sim["points"][k], sim["current"][k] + sim["wave"][k],
                           strict=True):
            a, b = (np.array([pt.x, pt.y, pt.z]) for pt in m.points)
            assert_allclose(a, p, rtol=0, atol=1e-12)
            assert_allclose(np.cross(b - a, v), 0.0, rtol=0, atol=1e-12)
        # the desired path, computed from the controller's parameters, ends where the
        # controller's desired joint states of this step put the end effector
        desired = deserialize_message(source[topics.DESIRED_JOINT_STATES][k][1], JointState)
        assert convert.ns_from_stamp(desired.header.stamp) == source[topics.JOINT_STATES][k][0]
        (path,) = by_ns["desired_path"]
        assert_allclose([path.points[-1].x, path.points[-1].y, path.points[-1].z],
                        scene.end_effector(np.asarray(desired.position), arm),
                        rtol=0, atol=1e-9)
        (surface,) = by_ns["surface"]
        tri = np.array([[p.x, p.y, p.z] for p in surface.points])
        ocean = simulate(scenario, 1)[3]  # the run's, as its /parameter_events say
        assert_allclose(tri[:, 2], scene.surface_elevation(tri[:, 0], tri[:, 1],
                                                           sim["t"][k], ocean),
                        rtol=0, atol=1e-12)


def test_quaternion_takes_z_onto_the_direction():
    rng = np.random.default_rng(4)
    for d in [*rng.normal(size=(20, 3)), np.array([0.0, 0.0, -2.0]), np.array([0, 0, 3.0])]:
        q = markers.quaternion_z_to(d)
        assert_allclose(np.linalg.norm(q), 1.0, rtol=0, atol=1e-12)
        assert_allclose(rotate(q, np.array([0.0, 0.0, 1.0])), d / np.linalg.norm(d),
                        rtol=0, atol=1e-12)


def test_a_step_already_published_is_not_published_again(tmp_path, context):
    write_run_bag(tmp_path / "run", "paper_case", 3)
    source = raw_messages(tmp_path / "run")
    node = VizNode(context=context)
    sent = []
    node.pub.publish = sent.append
    try:
        node.tick()
        assert sent == []  # no state yet
        for topic in FED:
            node._keep(topic)(source[topic][1][1])
        node.tick()
        node.tick()
        assert len(sent) == 1
        node._keep(topics.JOINT_STATES)(source[topics.JOINT_STATES][2][1])
        node.tick()
        assert len(sent) == 2
    finally:
        node.destroy_node()


@pytest.mark.process
def test_a_graph_run_with_the_viz_node_records_the_arm_where_pinocchio_puts_it(
        tmp_path, ros_env, launch):
    """The node graph with viz (as ./run.sh --viz starts it), all under /left (a namespace
    moves viz with its graph; test_run_sh runs it at the root): its recorder's bag holds
    /viz/markers whose joints are Pinocchio's at the step each is stamped with."""
    from uw_arm_sim.harness.lockstep import Graph

    launch("viz", "-p", "use_sim_time:=true", "-p", "rate:=50.0", "-r", "__ns:=/left",
           params=None)
    graph = Graph(tmp_path / "bag", "adaptive_robust", ros_env, steps=800, namespace="left")
    with graph:
        assert not any(graph.finish().values())
    arrays = bagio.bag_arrays(graph.bag)
    recorded = bagio.read_bag(graph.bag)[topics.VIZ_MARKERS]
    assert len(recorded) >= 2, "no markers recorded"
    step_of = {round(t * 1e9): k for k, t in enumerate(arrays["t"])}
    for _, msg in recorded:
        (joints,) = [m for m in msg.markers if m.ns == "joints"]
        k = step_of[convert.ns_from_stamp(joints.header.stamp)]
        drawn = np.array([[p.x, p.y, p.z] for p in joints.points])
        assert_allclose(drawn, pinocchio_points(str(arrays["robot_description"]),
                                                arrays["q"][k]), rtol=0, atol=1e-9)
