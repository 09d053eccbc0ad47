"""Links in any direction (uw_arm_sim.model.arm.segment_rotation, urdf.description_from_urdf).

A URDF whose links run along z, y, -z and skewed directions, with a turned fixed joint
inside the chain and continuous joints (test/urdf_arms.py), checked against Pinocchio's
own frame placements: each link's hydro points lie on the segment from its joint to the
next joint (the tool frame for the last) at the Gauss points, at random poses, to 1e-12;
the link frames are Pinocchio's. The same robot written with every link along +x (each
link frame turned, by a random roll about the link too) has the same dynamics to 1e-12.
An arm file's ``segment`` goes out to URDF and back to the same dynamics.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
import urdf_arms
from numpy.testing import assert_allclose
from test_pinocchio import random_arm
from test_urdf import assert_same_dynamics, hydro_of, pin_q

from uw_arm_sim.model import arm, dynamics, urdf

TOL = 1e-12  #: the same points and dynamics, from two computations of O(1) m and kg


def robot() -> tuple[str, arm.ArmDescription]:
    text = urdf_arms.urdf_text("robot5", urdf_arms.ROBOT_ROOT, urdf_arms.ROBOT_JOINTS)
    return text, urdf.description_from_urdf(text, urdf_arms.hydro(urdf_arms.ROBOT_JOINTS))


def base_placement(desc: arm.ArmDescription) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(np.array(desc.base_rpy)), np.array(desc.base))


def test_the_robots_links_run_as_its_urdf_places_them():
    _, desc = robot()
    ends = urdf_arms.segment_ends(urdf_arms.ROBOT_JOINTS)
    for link, direction in zip(desc.links, urdf_arms.DIRECTIONS, strict=True):
        end = ends[link.name]
        assert_allclose(link.length, np.linalg.norm(end), rtol=TOL)
        assert_allclose(link.segment, end / np.linalg.norm(end), atol=TOL)
        if direction in ("z", "-z", "y"):
            axis = "xyz".index(direction[-1])
            assert_allclose(abs(link.segment[axis]), 1.0, atol=TOL)


def test_hydro_points_lie_on_the_segments_of_pinocchios_frames():
    text, desc = robot()
    model = pin.buildModelFromXML(text)
    data = model.createData()
    ours = arm.model_from_description(desc)
    tool = model.getFrameId("tool0")
    x, w = np.polynomial.legendre.leggauss(desc.strip_points)
    share = 0.5 * (x + 1.0)  # the Gauss points' place along each segment, 0..1
    base = base_placement(desc)
    rng = np.random.default_rng(11)
    for _ in range(8):
        q = rng.uniform(-math.pi, math.pi, desc.dof)
        pin.forwardKinematics(model, data, pin_q(model, q))
        pin.updateFramePlacements(model, data)
        starts = [(base * data.oMi[j]).translation for j in range(1, model.njoints)]
        ends = starts[1:] + [(base * data.oMf[tool]).translation]
        want = np.concatenate([a + share[:, None] * (b - a)
                               for a, b in zip(starts, ends, strict=True)])
        assert_allclose(dynamics.hydro_points(q, ours), want, rtol=0, atol=TOL)
        assert_allclose(dynamics.reference_hydro_points(q, ours), want, rtol=0, atol=TOL)
        assert_allclose(dynamics.end_effector(q, ours), ends[-1], rtol=0, atol=TOL)
        # the link frames: the segment frames turned back (link = segment frame S^T)
        fr = dynamics.frames(q, ours)
        for i, j in enumerate(range(1, model.njoints)):
            placement = base * data.oMi[j]
            assert_allclose(fr.origin[i], placement.translation, rtol=0, atol=TOL)
            assert_allclose(fr.rotation[i] @ ours.segment_rotation[i].T, placement.rotation,
                            rtol=0, atol=TOL)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_robot_written_with_x_links_has_the_same_dynamics(seed):
    _, desc = robot()
    ends = urdf_arms.segment_ends(urdf_arms.ROBOT_JOINTS)
    rolls = np.random.default_rng(seed).uniform(-math.pi, math.pi, len(urdf_arms.MOVING))
    turn = {link: urdf_arms.onto(ends[link], roll)
            for link, roll in zip(urdf_arms.MOVING, rolls, strict=True)}
    joints = urdf_arms.rotated(urdf_arms.ROBOT_JOINTS, turn)
    text = urdf_arms.urdf_text("robot5", urdf_arms.ROBOT_ROOT, joints)
    along_x = urdf.description_from_urdf(text, urdf_arms.hydro(urdf_arms.ROBOT_JOINTS, turn))
    for link in along_x.links:  # the turned robot is written as arm files were, along +x
        assert_allclose(link.segment, (1.0, 0.0, 0.0), atol=TOL)
    # ddq as the torque H* ddq: this robot's wrist has H* ~ 1e-3 kg m^2, so ddq carries
    # H*'s condition number (~1e4)
    assert_same_dynamics(desc, along_x, ddq_as_torque=True)


def test_an_arm_files_segment_goes_out_to_urdf_and_back_to_the_same_dynamics():
    rng = np.random.default_rng(5)
    desc = random_arm(200, 4, fluid=True)
    desc = dataclasses.replace(desc, hydro_model="strip", links=tuple(
        dataclasses.replace(link, scale_joint=0, segment=tuple((v / np.linalg.norm(v)).tolist()))
        for link, v in zip(desc.links, rng.normal(size=(4, 3)), strict=True)))
    back = urdf.description_from_urdf(urdf.description_urdf(desc), hydro_of(desc))
    assert_allclose([link.segment for link in back.links],
                    [link.segment for link in desc.links], rtol=0, atol=TOL)
    assert_same_dynamics(desc, back)


def test_a_segment_that_is_not_a_unit_vector_is_refused():
    with pytest.raises(ValueError, match=r"link 'l': segment must be a unit vector"):
        arm.Link(name="l", segment=(1.0, 1.0, 0.0))


def test_an_x_link_is_its_link_frame_exactly():
    """+x needs no turn, so an arm file without ``segment`` keeps its numbers: no
    arithmetic is done on its arrays (the same bits on any machine)."""
    assert arm.segment_rotation((1.0, 0.0, 0.0)) is None
    desc = arm.paper_description("strip")
    model = arm.model_from_description(desc)
    assert model.drag_points[0][:, 1:].tolist() == [[0.0, 0.0]] * desc.strip_points
    assert model.joint_origin.tolist() == [list(link.origin) for link in desc.links]
    assert model.centroid.tolist() == [list(link.centroid) for link in desc.links]


@pytest.mark.parametrize("segment", [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0),
                                     (0.0, -0.6, 0.8), (-0.36, 0.48, 0.8)])
def test_a_segment_rotation_takes_x_onto_the_segment(segment):
    s = arm.segment_rotation(segment)
    assert s is not None
    assert_allclose(s @ np.array([1.0, 0.0, 0.0]), segment, atol=1e-15)
    assert_allclose(s.T @ s, np.eye(3), atol=1e-15)
    assert_allclose(np.linalg.det(s), 1.0, atol=1e-15)
