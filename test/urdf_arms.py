"""URDF arms written as robots are written, for the tests: links along z, y and skewed
directions, a fixed joint inside the chain, continuous and revolute joints, names with
underscores and digits, every kind of limit. Each arm is a list of :class:`Joint`
specifications; :func:`urdf_text` writes one, :func:`rotated` writes the same robot with
every moving link's frame turned by a given rotation (so each link may run along +x).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class Joint:
    """One URDF joint and its child link (the link's inertial; None: a bare frame)."""

    name: str
    kind: str  #: revolute, continuous or fixed
    parent: str
    child: str
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    limit: dict[str, float] | None = None
    mass: float | None = None
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  #: xx yy zz xy xz yz


def _n(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def urdf_text(name: str, root: str, joints: list[Joint]) -> str:
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">', f'  <link name="{root}"/>']
    for j in joints:
        parts.append(f'  <joint name="{j.name}" type="{j.kind}">')
        parts.append(f'    <parent link="{j.parent}"/>\n    <child link="{j.child}"/>')
        parts.append(f'    <origin xyz="{_n(j.origin)}" rpy="{_n(j.rpy)}"/>')
        if j.kind != "fixed":
            parts.append(f'    <axis xyz="{_n(j.axis)}"/>')
        if j.limit is not None:
            attrs = " ".join(f'{k}="{v!r}"' for k, v in j.limit.items())
            parts.append(f"    <limit {attrs}/>")
        parts.append("  </joint>")
        if j.mass is None:
            parts.append(f'  <link name="{j.child}"/>')
            continue
        keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        inertia = " ".join(f'{k}="{float(v)!r}"' for k, v in zip(keys, j.inertia, strict=True))
        parts += [f'  <link name="{j.child}">', "    <inertial>",
                  f'      <origin xyz="{_n(j.com)}" rpy="0.0 0.0 0.0"/>',
                  f'      <mass value="{j.mass!r}"/>', f"      <inertia {inertia}/>",
                  "    </inertial>", "  </link>"]
    return "\n".join(parts) + "\n</robot>\n"


def _inertia3(v: tuple[float, ...]) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def rotated(joints: list[Joint], turn: dict[str, np.ndarray]) -> list[Joint]:
    """The same robot with link L's frame turned by ``turn[L]`` (frame' = frame turn):
    joint origins S_P^T o, rotations S_P^T R S_C, axes S_C^T a, inertials S_C^T c and
    S_C^T I S_C (P the parent link, C the child)."""
    out = []
    for j in joints:
        sp, sc = turn.get(j.parent, np.eye(3)), turn.get(j.child, np.eye(3))
        r = sp.T @ pin.rpy.rpyToMatrix(np.array(j.rpy)) @ sc
        i3 = sc.T @ _inertia3(j.inertia) @ sc
        out.append(dataclasses.replace(
            j, origin=tuple(sp.T @ np.array(j.origin)), rpy=tuple(pin.rpy.matrixToRpy(r)),
            axis=tuple(sc.T @ np.array(j.axis)), com=tuple(sc.T @ np.array(j.com)),
            inertia=(i3[0, 0], i3[1, 1], i3[2, 2], i3[0, 1], i3[0, 2], i3[1, 2])))
    return out


def onto(d: np.ndarray, roll: float) -> np.ndarray:
    """A rotation S with S e_x = d (unit), turned by ``roll`` about d: built by
    Gram-Schmidt (not the project's segment_rotation)."""
    d = d / np.linalg.norm(d)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = helper - (helper @ d) * d
    y /= np.linalg.norm(y)
    z = np.cross(d, y)
    y, z = math.cos(roll) * y + math.sin(roll) * z, -math.sin(roll) * y + math.cos(roll) * z
    return np.column_stack((d, y, z))


#: A five-joint robot: a turret along z, an upper arm along y ending on a turned fixed
#: elbow block (a fixed joint inside the chain), a skewed forearm, a wrist along -z and
#: a continuous roll to a hand whose tool frame is skewed; every kind of limit.
ROBOT_JOINTS = [
    Joint("turret_yaw_1", "continuous", "base_link_0", "turret_link_1", origin=(0.0, 0.0, 0.05),
          axis=(0.0, 0.0, 1.0), limit={"effort": 30.0, "velocity": 2.5}, mass=1.5,
          com=(0.0, 0.01, 0.05), inertia=(0.004, 0.004, 0.0012, 0.0, 0.0, 0.0003)),
    Joint("shoulder_2", "revolute", "turret_link_1", "upper_arm_2", origin=(0.0, 0.0, 0.1),
          axis=(1.0, 0.0, 0.0), limit={"lower": -1.5, "upper": 1.2, "effort": 40.0,
                                       "velocity": 2.0},
          mass=2.0, com=(0.0, 0.15, 0.0), inertia=(0.02, 0.0015, 0.02, 0.0, 0.0, 0.0)),
    Joint("elbow_mount_fixed", "fixed", "upper_arm_2", "elbow_block", origin=(0.0, 0.3, 0.0),
          rpy=(0.3, 0.0, 0.0), mass=0.3, com=(0.0, 0.01, 0.0),
          inertia=(0.0003, 0.0002, 0.0003, 0.0, 0.0, 0.0)),
    Joint("elbow_3", "revolute", "elbow_block", "fore_arm_3", origin=(0.0, 0.0, 0.0),
          rpy=(-0.3, 0.1, 0.0), axis=(1.0, 0.0, 0.0),
          limit={"lower": -2.0, "upper": 2.0, "effort": 25.0, "velocity": 3.0},
          mass=1.2, com=(0.1, 0.05, 0.07), inertia=(0.006, 0.007, 0.005, 0.001, -0.0005,
                                                    0.0008)),
    Joint("wrist_pitch_4", "revolute", "fore_arm_3", "wrist_4", origin=(0.2, 0.1, 0.15),
          rpy=(0.2, -0.4, 0.5), axis=(0.0, 1.0, 0.0),
          limit={"lower": -1.0, "upper": 1.0, "effort": 10.0, "velocity": 3.0},
          mass=0.6, com=(0.0, 0.0, -0.04), inertia=(0.0008, 0.0008, 0.0002, 0.0, 0.0, 0.0)),
    Joint("wrist_roll_5", "continuous", "wrist_4", "hand_5", origin=(0.0, 0.0, -0.09),
          axis=(0.0, 0.0, -1.0), limit={"effort": 5.0, "velocity": 3.0}, mass=0.4,
          com=(0.0, -0.02, 0.02), inertia=(0.0004, 0.0003, 0.0003, 0.0, 0.0, 0.0)),
    Joint("tool0_joint", "fixed", "hand_5", "tool0", origin=(0.0, -0.06, 0.05)),
]
ROBOT_ROOT = "base_link_0"
#: the links a joint turns, base first; the direction each one's segment runs in its frame
MOVING = ("turret_link_1", "upper_arm_2", "fore_arm_3", "wrist_4", "hand_5")
DIRECTIONS = ("z", "y", "skewed", "-z", "skewed")


def segment_ends(joints: list[Joint]) -> dict[str, np.ndarray]:
    """Where each moving link's segment ends in its frame: the next moving joint (through
    fixed joints), for the last the farthest fixed frame (here: the tool frame)."""
    by_parent = {j.parent: j for j in joints}
    out = {}
    for link in MOVING:
        pose, at, far = pin.SE3.Identity(), link, np.zeros(3)
        while at in by_parent:
            j = by_parent[at]
            pose = pose * pin.SE3(pin.rpy.rpyToMatrix(np.array(j.rpy)), np.array(j.origin))
            if j.kind != "fixed":
                far = pose.translation.copy()
                break
            if np.linalg.norm(pose.translation) > np.linalg.norm(far):
                far = pose.translation.copy()
            at = j.child
        out[link] = far
    return out


def hydro(joints: list[Joint], turn: dict[str, np.ndarray] | None = None) -> dict:
    """A hydrodynamics mapping for the robot: per link, added mass symmetric about its
    segment (isotropic for the skewed ones), buoyancy off the centroid, drag; each vector
    given in the link's frame (turned by ``turn`` for a turned robot)."""
    turn = turn or {}
    ends = segment_ends(ROBOT_JOINTS)  # the unturned robot's, turned below
    links = {}
    for k, link in enumerate(MOVING):
        s = turn.get(link, np.eye(3))
        d = ends[link] / np.linalg.norm(ends[link])
        across = 0.4 + 0.1 * k
        # along a coordinate axis: diag(across) + (axial - across) d d^T, in the link's
        # (turned) frame; a skewed link: isotropic (a diagonal in no frame but its own)
        axial = 0.05 * (k + 1) if np.isclose(np.max(np.abs(d)), 1.0, atol=1e-12) \
            else across
        m = s.T @ (across * np.eye(3) + (axial - across) * np.outer(d, d)) @ s
        assert np.allclose(m, np.diag(np.diag(m)), atol=1e-12), link
        mass = tuple(np.diag(m))
        links[link] = {"added_mass": [float(v) for v in mass],
                       "added_inertia": [0.001 * (k + 1)] * 3,
                       "volume": 0.0004 * (k + 1), "drag": 2.0 + k, "radius": 0.03,
                       "buoyancy_centre": [float(v) for v in s.T @ np.array(
                           (0.01, 0.02 * k, -0.01))],
                       "coulomb": 0.05, "viscous": 0.02}
    return {"name": "robot5", "base": [0.1, -0.2, -2.0], "base_rpy": [0.1, -0.2, 0.3],
            "hydro_model": "strip", "strip_points": 4, "links": links}
