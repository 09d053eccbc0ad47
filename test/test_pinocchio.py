"""The n-link dynamics (uw_arm_sim.model.dynamics) against Pinocchio, an independent library.

Random arms of 2 to 7 links, seeded: random joint origins and rpy in the parent link
frame, unit joint axes in any direction, masses, centroids and full (6-number)
positive definite inertias, a random base pose, gravity down or in a random direction.
Each arm is built in Pinocchio by hand, from the description's numbers alone (the
rotations by ``pin.rpy.rpyToMatrix``, the inertia matrix from its six numbers): every
other joint as ``JointModelRevoluteUnaligned(axis)``, the rest as ``JointModelRZ`` in a
frame rotated so that its z is the axis (so both ways of placing a joint are checked).

In air (no added mass, volume, drag, friction) H, C dq, G, the Coriolis matrix and the
forward dynamics agree to 1e-10 absolute (measured: 3e-13 at most). Pinocchio's
``computeCoriolisMatrix`` is the Christoffel-consistent factorization too (the one
test_dynamics checks against finite differences of H), so the whole matrix is compared,
not only C dq. With the fluid on, what Pinocchio can represent is compared too:
buoyancy as a body of mass m - rho V at the combined centre, isotropic added mass as
a heavier rigid body, and the drag from each hydro point's Jacobian and link axis.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from uw_arm_sim.model import arm, dynamics

TOL = 1e-10  #: absolute; the arms are O(1): lengths < 1 m, masses < 3 kg, |dq| < 1.5 rad/s
LINKS = pytest.mark.parametrize("n", range(2, 8))
STATES = 6  #: random (q, dq) per arm


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _inertia_numbers(rng: np.random.Generator) -> tuple[float, ...]:
    """(Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a random positive definite 3x3 inertia."""
    a = rng.normal(size=(3, 3))
    m = 0.02 * a @ a.T + 0.005 * np.eye(3)
    return (m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2])


def random_arm(seed: int, n: int, fluid: bool = False, **arm_kw) -> arm.ArmDescription:
    """A random n-link arm; ``fluid`` adds added mass, volume, drag and a scaled link."""
    rng = np.random.default_rng(seed)
    links = []
    for i in range(n):
        length = rng.uniform(0.2, 0.6)
        mass = rng.uniform(0.5, 3.0)
        kw: dict = {}
        if fluid:
            kw = dict(added_mass=tuple(rng.uniform(0.0, 0.5 * mass, 3)),
                      added_inertia=tuple(rng.uniform(0.0, 0.002, 3)),
                      volume=rng.uniform(0.0, 0.8 * mass / 1025.0),
                      buoyancy_centre=tuple(rng.uniform(-0.1, 0.4, 3)),
                      drag=rng.uniform(0.2, 2.0),
                      drag_point=tuple(rng.uniform(-0.1, 0.5, 3)),
                      scale_joint=int(rng.integers(1, n + 1)) if i == n - 1 else 0)
        links.append(arm.Link(
            name=f"link{i + 1}", length=length, radius=0.04, mass=mass,
            centroid=tuple(rng.uniform(-0.2, 0.5, 3)), inertia=_inertia_numbers(rng),
            origin=tuple(rng.uniform(-0.4, 0.4, 3)),
            rpy=tuple(rng.uniform(-math.pi, math.pi, 3)), axis=tuple(_unit(rng)), **kw))
    gravity = tuple(9.8 * _unit(rng)) if seed % 2 else (0.0, 0.0, -9.8)
    kw = dict(base=tuple(rng.uniform(-1.0, 1.0, 3)),
              base_rpy=tuple(rng.uniform(-math.pi, math.pi, 3)), gravity=gravity,
              fluid_density=1025.0 if fluid else 0.0)
    kw.update(arm_kw)
    return arm.ArmDescription(name=f"random{n}", links=tuple(links), **kw)


def _inertia3(numbers: tuple[float, ...]) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = numbers
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


class PinArm:
    """The description built in Pinocchio; ``link_frame[i]``: frame of link i (an OP frame)."""

    def __init__(self, desc: arm.ArmDescription, body=None) -> None:
        """``body(i, link)`` gives (mass, lever, inertia) of link i's body (default: rigid)."""
        model = pin.Model()
        model.gravity = pin.Motion(np.array(desc.gravity), np.zeros(3))
        parent = 0
        # the parent link's frame in its Pinocchio joint frame (the base: in the world)
        prev = pin.SE3(pin.rpy.rpyToMatrix(*desc.base_rpy), np.array(desc.base))
        self.link_in_joint = []
        for i, link in enumerate(desc.links):
            placement = prev * pin.SE3(pin.rpy.rpyToMatrix(*link.rpy), np.array(link.origin))
            axis = np.array(link.axis)
            if i % 2:
                # joint about its own z, in a frame turned so that z is the axis:
                # link frame = joint frame * A^T with A z = axis
                a = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).matrix()
                jid = model.addJoint(parent, pin.JointModelRZ(),
                                     placement * pin.SE3(a, np.zeros(3)), link.name)
                here = pin.SE3(a.T, np.zeros(3))
            else:
                jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis), placement,
                                     link.name)
                here = pin.SE3.Identity()
            mass, lever, inertia3 = body(i, link) if body else (
                link.mass, np.array(link.centroid), _inertia3(link.inertia))
            model.appendBodyToJoint(jid, pin.Inertia(mass, lever, inertia3), here)
            model.addFrame(pin.Frame(f"{link.name}_frame", jid, here, pin.FrameType.OP_FRAME))
            self.link_in_joint.append((jid, here))
            parent, prev = jid, here
        tip = prev * pin.SE3(np.eye(3), np.array([desc.links[-1].length, 0.0, 0.0]))
        model.addFrame(pin.Frame("tip", parent, tip, pin.FrameType.OP_FRAME))
        self.model, self.data, self.desc = model, model.createData(), desc

    def add_point(self, i: int, point: np.ndarray) -> int:
        """An OP frame at ``point`` (link i's axes), oriented as link i; its id."""
        jid, here = self.link_in_joint[i]
        name = f"p{len(self.model.frames)}"
        self.model.addFrame(pin.Frame(name, jid, here * pin.SE3(np.eye(3), point),
                                      pin.FrameType.OP_FRAME))
        self.data = self.model.createData()
        return self.model.getFrameId(name)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        h = pin.crba(self.model, self.data, q)
        return np.triu(h) + np.triu(h, 1).T

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.model, self.data, q)

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C dq: the RNEA with zero acceleration, less gravity."""
        return pin.nonLinearEffects(self.model, self.data, q, dq) - self.gravity(q)


def _states(seed: int, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(1000 + seed)
    return [(rng.uniform(-math.pi, math.pi, n), rng.uniform(-1.5, 1.5, n))
            for _ in range(STATES)]


@LINKS
def test_inertia_bias_gravity_coriolis(n: int) -> None:
    """H (crba), C dq (nonLinearEffects - G and rnea at zero ddq, zero gravity), G, C."""
    desc = random_arm(n, n)
    model, p = arm.model_from_description(desc), PinArm(desc)
    weightless = p.model.copy()
    weightless.gravity = pin.Motion.Zero()
    worst = {"H": 0.0, "Cdq": 0.0, "G": 0.0, "C": 0.0}
    for q, dq in _states(n, n):
        fr = dynamics.frames(q, model)
        worst["H"] = max(worst["H"], np.abs(dynamics.inertia(q, model)
                                            - p.mass_matrix(q)).max())
        bias = p.bias(q, dq)
        worst["Cdq"] = max(worst["Cdq"],
                           np.abs(dynamics.coriolis_product(fr, dq, dq) - bias).max())
        worst["G"] = max(worst["G"], np.abs(dynamics.gravity(q, model) - p.gravity(q)).max())
        c = pin.computeCoriolisMatrix(p.model, p.data, q, dq)
        worst["C"] = max(worst["C"], np.abs(dynamics.coriolis(q, dq, model) - c).max())
        # the two Pinocchio routes to C dq agree (the comparison is not of one call alone)
        np.testing.assert_allclose(pin.rnea(weightless, weightless.createData(), q, dq,
                                            np.zeros(n)), bias, rtol=0, atol=TOL)
        np.testing.assert_allclose(c @ dq, bias, rtol=0, atol=TOL)
    # measured over n = 2..7: H 7e-15, C dq 2.4e-14, G 6.4e-14, C 1.8e-14 (|H| < 7, |G| < 50)
    assert max(worst.values()) < TOL, worst


@LINKS
def test_forward_dynamics_and_kinematics(n: int) -> None:
    """joint_acceleration = ABA; end effector, link origins and centroids = Pinocchio's."""
    desc = random_arm(n, n)
    model, p = arm.model_from_description(desc), PinArm(desc)
    rng = np.random.default_rng(2000 + n)
    tip = p.model.getFrameId("tip")
    for q, dq in _states(n, n):
        tau = rng.uniform(-5.0, 5.0, n)
        ddq = dynamics.joint_acceleration(q, dq, tau, np.zeros((model.n_points, 3)), model)
        # ABA: ddq is O(10) rad/s^2 here; the same 1e-10 is asked of it, relative to 10
        np.testing.assert_allclose(ddq, pin.aba(p.model, p.data, q, dq, tau), rtol=0,
                                   atol=TOL * max(1.0, np.abs(ddq).max()))
        pin.forwardKinematics(p.model, p.data, q)
        pin.updateFramePlacements(p.model, p.data)
        np.testing.assert_allclose(dynamics.end_effector(q, model),
                                   p.data.oMf[tip].translation, rtol=0, atol=TOL)
        fr = dynamics.frames(q, model)
        for i, link in enumerate(desc.links):
            placement = p.data.oMf[p.model.getFrameId(f"{link.name}_frame")]
            np.testing.assert_allclose(fr.origin[i], placement.translation, rtol=0, atol=TOL)
            np.testing.assert_allclose(fr.rotation[i], placement.rotation, rtol=0, atol=TOL)
            np.testing.assert_allclose(dynamics.centroids(q, model)[i],
                                       placement.act(np.array(link.centroid)), rtol=0,
                                       atol=TOL)


@LINKS
def test_buoyancy_is_gravity_on_the_net_body(n: int) -> None:
    """G* with buoyancy (and added mass, which G* must not see) = Pinocchio's G for bodies
    of mass m - rho V at (m c - rho V b) / (m - rho V)."""
    desc = random_arm(n, n, fluid=True)
    model = arm.model_from_description(desc)

    def net(i: int, link: arm.Link) -> tuple[float, np.ndarray, np.ndarray]:
        lift = desc.fluid_density * link.volume
        centre = np.array(link.buoyancy_centre if link.buoyancy_centre is not None
                          else link.centroid)
        mass = link.mass - lift
        return mass, (link.mass * np.array(link.centroid) - lift * centre) / mass, np.eye(3)

    p = PinArm(desc, body=net)
    for q, _ in _states(n, n):
        np.testing.assert_allclose(dynamics.gravity(q, model), p.gravity(q), rtol=0, atol=TOL)


@LINKS
def test_isotropic_added_mass_is_a_heavier_body(n: int) -> None:
    """Added mass (m_a, m_a, m_a) and added inertia J_a at the centroid, constant (no
    scale_joint): H*, C* and G* are Pinocchio's for mass m + m_a, inertia I + diag(J_a)
    (gravity then acts on m + m_a: G is compared with the dry masses separately)."""
    base = random_arm(n, n)
    rng = np.random.default_rng(3000 + n)
    links = tuple(replace(link, added_mass=(m_a, m_a, m_a),
                          added_inertia=tuple(rng.uniform(0.0, 0.01, 3)))
                  for link, m_a in zip(base.links, rng.uniform(0.1, 3.0, n), strict=True))
    desc = replace(base, links=links)
    model = arm.model_from_description(desc)

    def heavier(i: int, link: arm.Link) -> tuple[float, np.ndarray, np.ndarray]:
        return (link.mass + link.added_mass[0], np.array(link.centroid),
                _inertia3(link.inertia) + np.diag(link.added_inertia))

    p, dry = PinArm(desc, body=heavier), PinArm(desc)
    for q, dq in _states(n, n):
        np.testing.assert_allclose(dynamics.inertia(q, model), p.mass_matrix(q), rtol=0,
                                   atol=TOL)
        np.testing.assert_allclose(dynamics.coriolis(q, dq, model),
                                   pin.computeCoriolisMatrix(p.model, p.data, q, dq),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.gravity(q, model), dry.gravity(q), rtol=0,
                                   atol=TOL)


@LINKS
@pytest.mark.parametrize("hydro_model", ["lumped", "strip"])
def test_drag_from_point_jacobians(n: int, hydro_model: str) -> None:
    """D = sum_p J_p^T b_p w_p |w_p| with J_p, the link axis and the hydro points from
    Pinocchio frames; the points from the description (drag_point, or Gauss-Legendre on
    [0, length] with weights b w_g / length); b of the scaled link times |cos q_j|."""
    desc = random_arm(n, n, fluid=True, hydro_model=hydro_model, strip_points=3)
    model, p = arm.model_from_description(desc), PinArm(desc)
    points = []  # (link, frame id, b)
    for i, link in enumerate(desc.links):
        if hydro_model == "lumped":
            points.append((i, p.add_point(i, np.array(link.drag_point)), link.drag))
        else:
            x, w = np.polynomial.legendre.leggauss(3)
            for s, ws in zip(0.5 * link.length * (x + 1.0), 0.5 * w, strict=True):
                points.append((i, p.add_point(i, np.array([s, 0.0, 0.0])), link.drag * ws))
    rng = np.random.default_rng(4000 + n)
    for q, dq in _states(n, n):
        u = rng.uniform(-1.0, 1.0, (len(points), 3))
        pin.computeJointJacobians(p.model, p.data, q)
        pin.updateFramePlacements(p.model, p.data)
        expected, positions = np.zeros(n), []
        for (i, fid, b), u_p in zip(points, u, strict=True):
            jac = pin.getFrameJacobian(p.model, p.data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            axis = p.data.oMf[fid].rotation[:, 0]
            j = desc.links[i].scale_joint
            b = b * (abs(math.cos(q[j - 1])) if j else 1.0)
            rel = jac @ dq - u_p
            w = rel - (rel @ axis) * axis
            expected += jac.T @ (b * np.linalg.norm(w) * w)
            positions.append(p.data.oMf[fid].translation)
        np.testing.assert_allclose(dynamics.hydro_points(q, model), np.array(positions),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.drag(q, dq, u, model), expected, rtol=0, atol=TOL)
