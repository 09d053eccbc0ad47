"""The arm as URDF (uw_arm_sim/model/urdf.py), out and in, checked with Pinocchio's parser.

Out: the URDF the plant publishes on /robot_description, loaded by Pinocchio, has the
project's kinematics (every link frame, the tip) and dry rigid-body dynamics (H, C dq, G)
to 1e-10, for the paper arm, the shipped arms and random 3-D arms.
In: a URDF with its hydrodynamics file is the described arm: a description written out
and read back (and the shipped alpha5 against its hand-written twin) gives the same
H*, C* dq, G*, F, D to 1e-12; fixed joints are merged; other joints are refused by name.
"""
from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose
from test_pinocchio import random_arm

from uw_arm_sim.model import arm, arm_files, dynamics, urdf

REPO = Path(__file__).resolve().parent.parent
SHIPPED = ("paper", "vertical_two_link", "three_link", "four_link", "alpha5")
KINEMATICS_TOL = DYNAMICS_TOL = 1e-10  #: out: arms of O(1) m, kg, rad/s
SAME_TOL = 1e-12  #: in: the same numbers, through a decimal URDF and back


def dry(desc: arm.ArmDescription) -> arm.ArmDescription:
    """The rigid arm in air: what a URDF means."""
    links = tuple(dataclasses.replace(
        link, added_mass=(0.0, 0.0, 0.0), added_inertia=(0.0, 0.0, 0.0), volume=0.0,
        drag=0.0, coulomb=0.0, viscous=0.0, scale_joint=0) for link in desc.links)
    return dataclasses.replace(desc, links=links, fluid_density=0.0)


def pin_q(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles q (continuous joints are cos, sin)."""
    out = []
    for j in range(1, model.njoints):
        out += [math.cos(q[j - 1]), math.sin(q[j - 1])] if model.joints[j].nq == 2 \
            else [q[j - 1]]
    return np.array(out)


def described_arms() -> list[tuple[str, arm.ArmDescription]]:
    out = [("paper_description", arm.paper_description())]
    out += [(name, arm_files.load_description(name)) for name in SHIPPED]
    out += [(f"random{n}", random_arm(100 + n, n, fluid=True)) for n in (2, 4, 7)]
    return out


@pytest.mark.parametrize(("name", "desc"), described_arms(), ids=lambda v: str(v)[:20])
def test_published_urdf_has_the_projects_kinematics_and_dry_dynamics(name, desc):
    text = urdf.description_urdf(desc)
    model = pin.buildModelFromXML(text)
    assert tuple(model.names[j] for j in range(1, model.njoints)) == \
        desc.joint_names  # the names of /joint_states
    model.gravity = pin.Motion(np.array(desc.gravity), np.zeros(3))
    data = model.createData()
    ours = arm.model_from_description(dry(desc))
    link_names = urdf.urdf_link_names(desc)
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, dq = rng.uniform(-math.pi, math.pi, desc.dof), rng.uniform(-1.5, 1.5, desc.dof)
        qp = pin_q(model, q)
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        fr = dynamics.frames(q, ours)
        for i, link in enumerate(link_names):
            placement = data.oMf[model.getFrameId(link)]
            assert_allclose(placement.translation, fr.origin[i], atol=KINEMATICS_TOL)
            assert_allclose(placement.rotation, fr.rotation[i], atol=KINEMATICS_TOL)
        assert_allclose(data.oMf[model.getFrameId(urdf.TIP_LINK)].translation,
                        dynamics.end_effector(q, ours), atol=KINEMATICS_TOL)
        assert_allclose(pin.crba(model, data, qp), dynamics.inertia(q, ours),
                        atol=DYNAMICS_TOL)
        still = np.zeros((ours.n_points, 3))
        assert_allclose(pin.nonLinearEffects(model, data, qp, dq),
                        dynamics.coriolis_product(fr, dq, dq) + dynamics.gravity(q, ours)
                        + dynamics.drag(q, dq, still, ours), atol=DYNAMICS_TOL)
        assert_allclose(pin.computeGeneralizedGravity(model, data, qp),
                        dynamics.gravity(q, ours), atol=DYNAMICS_TOL)


def hydro_of(desc: arm.ArmDescription) -> dict:
    """The hydrodynamics mapping that, with the description's URDF, is the description."""
    d = arm.description_to_dict(desc)
    names = urdf.urdf_link_names(desc)
    # the segment too: a URDF's own would run to the next joint
    links = {name: {**{k: v for k, v in link.items() if k not in urdf.URDF_FIELDS},
                    "segment": list(given.segment)}
             for name, link, given in zip(names, d.pop("links"), desc.links, strict=True)}
    return {**{k: v for k, v in d.items() if k in urdf.ARM_FIELDS}, "base": [0.0, 0.0, 0.0],
            "base_rpy": [0.0, 0.0, 0.0], "name": desc.name, "links": links}


def assert_same_dynamics(a: arm.ArmDescription, b: arm.ArmDescription, seed: int = 3,
                         ddq_as_torque: bool = False) -> None:
    """H*, C* dq, G*, F, D, the hydro points and the end effector to SAME_TOL; ddq to
    SAME_TOL relative, or (``ddq_as_torque``) H* times the two ddq's difference, N m."""
    ma, mb = arm.model_from_description(a), arm.model_from_description(b)
    rng = np.random.default_rng(seed)
    q, dq = rng.uniform(-math.pi, math.pi, (6, a.dof)), rng.uniform(-1.5, 1.5, (6, a.dof))
    u = rng.uniform(-0.5, 0.5, (6, ma.n_points, 3))
    tau = rng.uniform(-2.0, 2.0, (6, a.dof))
    fa, fb = dynamics.frames(q, ma), dynamics.frames(q, mb)
    for got, want in (
            (dynamics.inertia(q, mb), dynamics.inertia(q, ma)),
            (dynamics.coriolis_product(fb, dq, dq), dynamics.coriolis_product(fa, dq, dq)),
            (dynamics.gravity(q, mb), dynamics.gravity(q, ma)),
            (dynamics.friction(dq, mb), dynamics.friction(dq, ma)),
            (dynamics.drag(q, dq, u, mb), dynamics.drag(q, dq, u, ma)),
            (dynamics.hydro_points(q, mb), dynamics.hydro_points(q, ma)),
            (dynamics.end_effector(q, mb), dynamics.end_effector(q, ma))):
        assert_allclose(got, want, rtol=0, atol=SAME_TOL)
    ddq_a = dynamics.joint_acceleration(q, dq, tau, u, ma)
    ddq_b = dynamics.joint_acceleration(q, dq, tau, u, mb)
    if ddq_as_torque:
        assert_allclose(np.einsum("...ij,...j->...i", dynamics.inertia(q, ma), ddq_b - ddq_a),
                        0.0, rtol=0, atol=SAME_TOL)
        return
    # ddq = H*^-1 (...): relative, since a light roll joint's H* is small (alpha5: 1e-4)
    assert_allclose(ddq_b, ddq_a, rtol=SAME_TOL, atol=SAME_TOL)


@pytest.mark.parametrize(("name", "desc"), described_arms(), ids=lambda v: str(v)[:20])
def test_a_urdf_and_its_hydrodynamics_are_the_described_arm(name, desc):
    desc = dataclasses.replace(desc, links=tuple(dataclasses.replace(link, scale_joint=0)
                                                 for link in desc.links))
    back = urdf.description_from_urdf(urdf.description_urdf(desc), hydro_of(desc))
    assert back.dof == desc.dof and back.name == desc.name
    assert_same_dynamics(desc, back)


def test_shipped_alpha5_urdf_is_its_hand_described_twin():
    """The URDF's inertials (the jaws merged into the wrist by the parser) against the
    same arm written as an arm file by hand, with the merge done by hand."""
    got = arm_files.load_description("alpha5")
    wrist, jaws = (0.115, 0.025, (2.3e-05, 3.6e-05)), (0.08, 0.07, (1.0e-05, 2.0e-05))
    m = wrist[0] + jaws[0]
    c = (wrist[0] * wrist[1] + jaws[0] * jaws[1]) / m
    i_yy = sum(mi * (ci - c) ** 2 + ii[1] for mi, ci, ii in (wrist, jaws))
    def cylinder(name, length, mass, centroid, inertia, origin, axis, ma, volume, drag,
                 friction):
        return arm.Link(name=name, length=length, radius=0.02, mass=mass,
                        centroid=(centroid, 0.0, 0.0), inertia=inertia,
                        origin=(origin, 0.0, 0.0), axis=axis, added_mass=(0.0, ma, ma),
                        volume=volume, drag=drag, coulomb=friction, viscous=friction)
    roll, bend = (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)
    twin = arm.ArmDescription(name="alpha5", base=(0.0, 0.0, -2.0), hydro_model="strip",
                              strip_points=3, links=(
        cylinder("m3_inline_link", 0.15, 0.341, 0.075, (6.8e-05, 0.000673, 0.000673), 0.0,
                 roll, 0.193, 0.000188, 3.69, 0.05),
        cylinder("m2_upper_link", 0.145, 0.194, 0.0725, (3.9e-05, 0.000359, 0.000359), 0.15,
                 bend, 0.187, 0.000182, 3.57, 0.05),
        cylinder("m2_fore_link", 0.16, 0.429, 0.08, (8.6e-05, 0.000958, 0.000958), 0.145,
                 bend, 0.206, 0.000201, 3.94, 0.05),
        cylinder("m1_wrist_link", 0.09, m, c, (3.3e-05, i_yy, i_yy), 0.16, roll, 0.116,
                 0.000113, 2.21, 0.02)))
    assert got.dof == 4 and [link.name for link in got.links] == \
        [link.name for link in twin.links]
    assert_same_dynamics(twin, got)


def chain(*joints: str) -> str:
    """A URDF of links l0..ln joined by joints 'name:type[:parent]'."""
    parts = ['<robot name="r"><link name="l0"/>']
    for i, spec in enumerate(joints, start=1):
        name, kind, *parent = spec.split(":")
        parent_link = parent[0] if parent else f"l{i - 1}"
        parts.append(
            f'<joint name="{name}" type="{kind}"><parent link="{parent_link}"/>'
            f'<child link="l{i}"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>'
            '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
            '</link>')
    return "".join(parts) + "</robot>"


@pytest.mark.parametrize(("urdf_text", "words"), [
    (chain("a:revolute", "slide:prismatic"), "joint 'slide' is PZ"),
    (chain("a:revolute", "free:floating"), "joint 'free'"),
    (chain("a:revolute", "b:revolute", "c:revolute:l1"), "joint 'c' branches off joint 'a'"),
    (chain("a:fixed"), "no revolute or continuous joint"),
    ("<robot name='r'><link name='a'/>", "not a URDF"),
])
def test_a_urdf_that_is_not_a_revolute_chain_is_refused_naming_the_joint(urdf_text, words):
    with pytest.raises(ValueError, match=words):
        urdf.description_from_urdf(urdf_text, {"links": {}}, where="my.urdf")


def test_a_bad_hydrodynamics_file_names_the_link_and_field(tmp_path):
    text = chain("a:revolute", "b:revolute")
    for hydro, words in (
            ({"links": {"l2": {"drag": -1.0}}}, "link 'l2': drag must be"),
            ({"links": {"l9": {"drag": 1.0}}}, r"links \['l9'\] are not links"),
            ({"links": {"l1": {"mass": 2.0}}}, r"links.l1: \['mass'\] come from the URDF"),
            ({"links": {"l1": {"dragg": 1.0}}}, "links.l1: unknown keys"),
            ({"depth": 3.0}, "unknown keys"),
    ):
        with pytest.raises(ValueError, match=words):
            urdf.description_from_urdf(text, hydro, where="my.urdf")
    # the last link's length: from a fixed frame beyond it, else it must be given
    with pytest.raises(ValueError, match="link 'l2': no length"):
        urdf.description_from_urdf(text, {})
    assert urdf.description_from_urdf(text, {"links": {"l2": {"length": 0.2}}}) \
        .links[-1].length == 0.2
    hydro = tmp_path / "arm.yaml"
    hydro.write_text("urdf: missing.urdf\n")
    with pytest.raises(ValueError, match="missing.urdf"):
        arm_files.load_description(str(hydro))


def test_a_fixed_joint_is_merged_into_its_parent():
    """Two links joined by a fixed joint are one link of their combined inertia."""
    split = chain("a:revolute", "weld:fixed", "b:revolute").replace(
        'name="weld" type="fixed"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>',
        'name="weld" type="fixed"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/>')
    got = urdf.description_from_urdf(split, {"links": {"l3": {"length": 0.3}}})
    assert [link.name for link in got.links] == ["l1", "l3"]
    l1 = got.links[0]
    assert l1.mass == 2.0
    assert_allclose(l1.centroid, (0.15, 0.0, 0.0), atol=1e-15)
    # each 0.01 about its own centroid, plus m d^2 (d = 0.05) about y and z
    assert_allclose(l1.inertia, (0.02, 0.025, 0.025, 0.0, 0.0, 0.0), atol=1e-15)
    assert_allclose(got.links[1].origin, (0.4, 0.0, 0.0), atol=1e-15)


def test_a_scenario_can_name_a_urdf_arm():
    from uw_arm_sim.experiment.arm_scenario import load_arm_scenario

    sc = load_arm_scenario(REPO / "config" / "alpha5.yaml")
    assert sc.description == arm_files.load_description("alpha5")
    assert sc.description.dof == 4


@pytest.mark.parametrize("arm_name", ["", "three_link", "alpha5"])
def test_plant_publishes_its_arm_as_urdf_latched_for_a_late_reader(context, arm_name):
    """/robot_description as robot_state_publisher offers it: a reader with its QoS
    (reliable, transient local, depth 1) that matches after the plant published gets the
    URDF; Pinocchio loads it, and its joints are those the plant's /joint_states names."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from uw_arm_sim.graph import topics
    from uw_arm_sim.model import paper_arm
    from uw_arm_sim.plant.node import PlantNode

    plant = PlantNode(context=context, parameter_overrides=[
        Parameter("arm_description", value=arm_name)])
    reader = Node("rviz_like", context=context)
    got: list[str] = []
    reader.create_subscription(String, topics.ROBOT_DESCRIPTION, lambda m: got.append(m.data),
                               QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                          durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(reader)
    try:
        deadline = time.monotonic() + 30.0
        while not got:
            assert time.monotonic() < deadline, "no /robot_description within 30 s"
            executor.spin_once(timeout_sec=0.05)
        desc = arm_files.load_description(arm_name) if arm_name else \
            urdf.paper_description_of(paper_arm.ArmParams())
        assert got[0] == urdf.robot_description(desc)
        model = pin.buildModelFromXML(got[0])
        assert tuple(model.names[1:]) == tuple(plant.joint_names)
    finally:
        executor.shutdown()
        reader.destroy_node()
        plant.destroy_node()


def test_paper_urdf_is_the_paper_arm():
    """The paper case's URDF: Table 1's rigid arm, H to 1e-12 of the paper plant's dry H."""
    from uw_arm_sim.model import paper_arm

    p = dataclasses.replace(paper_arm.ArmParams(), m_ad1=0.0, m_ad2=0.0, I_ad1=0.0, I_ad2=0.0)
    desc = urdf.paper_description_of(paper_arm.ArmParams())
    model = pin.buildModelFromXML(urdf.description_urdf(desc))
    data = model.createData()
    for q in np.random.default_rng(1).uniform(-math.pi, math.pi, (5, 2)):
        assert_allclose(pin.crba(model, data, pin_q(model, q)),
                        paper_arm.inertia(q, p), atol=SAME_TOL)


def test_a_bare_urdf_is_the_dry_arm_at_the_default_base():
    """A .urdf as arm_description: its inertials and friction, no water terms; the last
    link's length reaches the farthest frame fixed to it (alpha5's tool frame)."""
    bare = arm_files.load_description(str(REPO / "config" / "arms" / "alpha5.urdf"))
    wet = arm_files.load_description("alpha5")
    assert bare.base == arm.ArmDescription().base
    assert [link.length for link in bare.links] == [link.length for link in wet.links]
    assert all(link.volume == 0.0 and link.drag == 0.0 and link.added_mass == (0.0,) * 3
               for link in bare.links)
    assert [(link.coulomb, link.viscous) for link in bare.links] == \
        [(link.coulomb, link.viscous) for link in wet.links]
