"""The arm as ROS describes arms: a URDF out of a description, and a description out of a
URDF and a hydrodynamics file.

Pure (no ROS). The writer builds the XML with ``xml.etree``; the reader parses with
Pinocchio's URDF parser (``pinocchio.buildModelFromXML``), never by hand, and takes from
it what a URDF holds: the chain, each joint's placement and axis, each link's inertial
(fixed joints merged into their parent by the parser), joint damping and friction. What
a URDF does not hold (added mass and inertia, volume, centre of buoyancy, drag, where
the link's segment ends, the base's place in the sea) comes from the hydrodynamics
mapping, keyed by link name (docs/arm_files.md, "From URDF").

A written URDF has a root link ``world`` (z up, the surface at z = 0), a fixed joint
``base`` to ``base_link`` at the description's base pose, the description's joints (the
names of /joint_states; ``revolute`` with their position limits, else ``continuous``),
each link named as in the description, and a fixed ``tip`` link at the end effector.
Link frames are the description's: frame i = frame i-1 * origin_i * rpy_i *
Rot(axis_i, q_i), URDF's own convention. An arm read from a URDF is published as that
URDF, unchanged, with what the plant adds (the world and the tip) after it, apart and
named ``uw_arm_*`` (:func:`robot_description`).
"""
from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from typing import Any

import numpy as np

from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.arm import (
    ArmDescription,
    Link,
    _coerce,
    inertia_matrix,
    paper_description,
)

ROOT_LINK, BASE_LINK, TIP_LINK = "world", "base_link", "tip"

#: Pinocchio joint models that a revolute or continuous URDF joint becomes.
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
             "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
             "JointModelRevoluteUnboundedUnaligned")

#: Arm-level fields a hydrodynamics file may set (those of ArmDescription but name, links).
ARM_FIELDS = ("base", "base_rpy", "gravity", "fluid_density", "hydro_model", "strip_points",
              "coulomb_velocity", "joint_stops")
#: Link fields that come from the URDF, refused in a hydrodynamics file.
URDF_FIELDS = ("name", "mass", "centroid", "inertia", "origin", "rpy", "axis", "joint",
               "position_limits", "velocity_limit", "effort_limit")
#: What the plant adds to an arm's own URDF (:func:`robot_description`).
ADDED_WORLD, ADDED_BASE_JOINT = "world", "uw_arm_base"
ADDED_TIP, ADDED_TIP_JOINT = "uw_arm_tip", "uw_arm_tip_joint"


def _numbers(values: Any) -> str:
    return " ".join(repr(float(v)) for v in values)


def urdf_link_names(desc: ArmDescription) -> tuple[str, ...]:
    """The URDF link of each description link: its name, or ``link<i>`` where the name is
    taken (by an earlier link or the root, base and tip links) or not a plain name."""
    used = {ROOT_LINK, BASE_LINK, TIP_LINK}
    out = []
    for i, link in enumerate(desc.links):
        name = link.name
        if name in used or not name or any(c.isspace() or c in "<>&\"'" for c in name):
            name = f"link{i + 1}"
            while name in used:
                name = f"_{name}"
        used.add(name)
        out.append(name)
    return tuple(out)


def _limit(joint: ET.Element, link: Link) -> None:
    """The joint's <limit>: URDF wants effort and velocity in it (0: none given)."""
    if link.position_limits is None and link.velocity_limit is None \
            and link.effort_limit is None:
        return
    values = {"effort": repr(float(link.effort_limit or 0.0)),
              "velocity": repr(float(link.velocity_limit or 0.0))}
    if link.position_limits is not None:
        values = {"lower": repr(float(link.position_limits[0])),
                  "upper": repr(float(link.position_limits[1])), **values}
    ET.SubElement(joint, "limit", values)


def robot_description(desc: ArmDescription) -> str:
    """What the plant publishes on /robot_description: an arm read from a URDF as that
    URDF, its text unchanged, then what the plant adds, apart, in a comment-headed block:
    the ``world`` link with the fixed joint ``uw_arm_base`` to the URDF's root link at
    the base pose (none for a root named ``world``) and the ``uw_arm_tip`` link at the
    end of the last segment. Any other arm: :func:`description_urdf`."""
    if not desc.source_urdf:
        return description_urdf(desc)
    import pinocchio as pin

    model = pin.buildModelFromXML(desc.source_urdf)
    root = model.frames[1].name
    last = desc.links[-1]
    taken = {f.name for f in model.frames} | {model.names[j] for j in range(model.njoints)}
    added = {ADDED_TIP, ADDED_TIP_JOINT} | ({ADDED_WORLD, ADDED_BASE_JOINT}
                                           if root != ROOT_LINK else set())
    clash = sorted(added & taken)
    if clash:
        raise ValueError(f"the URDF names {clash}, which the plant adds to it")
    tip = tuple(last.length * v for v in last.segment)
    lines = ["  <!-- added by the uw_arm plant, not in the arm's URDF: the world (z up, the "
             "surface at z = 0) and the end of the last link's segment -->"]
    if root != ROOT_LINK:
        lines += [f'  <link name="{ADDED_WORLD}"/>',
                  f'  <joint name="{ADDED_BASE_JOINT}" type="fixed">',
                  f'    <parent link="{ADDED_WORLD}"/>', f'    <child link="{root}"/>',
                  f'    <origin xyz="{_numbers(desc.base)}" rpy="{_numbers(desc.base_rpy)}"/>',
                  "  </joint>"]
    lines += [f'  <link name="{ADDED_TIP}"/>',
              f'  <joint name="{ADDED_TIP_JOINT}" type="fixed">',
              f'    <parent link="{last.name}"/>', f'    <child link="{ADDED_TIP}"/>',
              f'    <origin xyz="{_numbers(tip)}" rpy="0.0 0.0 0.0"/>', "  </joint>"]
    text = desc.source_urdf
    end = text.rindex("</robot>")
    return text[:end] + "\n".join(lines) + "\n" + text[end:]


def description_urdf(desc: ArmDescription) -> str:
    """The URDF of the arm: its rigid bodies, joints and a cylinder along each link.

    Only what a URDF means is in it: the dry rigid arm and its joints' limits (the
    water's terms are the description's); the joints named as on /joint_states.
    """
    names = desc.joint_names
    robot = ET.Element("robot", name=desc.name)
    ET.SubElement(robot, "link", name=ROOT_LINK)
    base = ET.SubElement(robot, "joint", name="base", type="fixed")
    ET.SubElement(base, "parent", link=ROOT_LINK)
    ET.SubElement(base, "child", link=BASE_LINK)
    ET.SubElement(base, "origin", xyz=_numbers(desc.base), rpy=_numbers(desc.base_rpy))
    ET.SubElement(robot, "link", name=BASE_LINK)
    parent = BASE_LINK
    for link, name, joint_name in zip(desc.links, urdf_link_names(desc), names, strict=True):
        joint = ET.SubElement(robot, "joint", name=joint_name, type="continuous"
                              if link.position_limits is None else "revolute")
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=name)
        ET.SubElement(joint, "origin", xyz=_numbers(link.origin), rpy=_numbers(link.rpy))
        ET.SubElement(joint, "axis", xyz=_numbers(link.axis))
        _limit(joint, link)
        if link.coulomb or link.viscous:
            ET.SubElement(joint, "dynamics", damping=repr(float(link.viscous)),
                          friction=repr(float(link.coulomb)))
        body = ET.SubElement(robot, "link", name=name)
        inertial = ET.SubElement(body, "inertial")
        ET.SubElement(inertial, "origin", xyz=_numbers(link.centroid), rpy="0.0 0.0 0.0")
        ET.SubElement(inertial, "mass", value=repr(float(link.mass)))
        i3 = inertia_matrix(link.inertia)
        ET.SubElement(inertial, "inertia", {
            key: repr(float(i3[r, c])) for key, (r, c) in (
                ("ixx", (0, 0)), ("iyy", (1, 1)), ("izz", (2, 2)), ("ixy", (0, 1)),
                ("ixz", (0, 2)), ("iyz", (1, 2)))})
        if link.radius > 0.0:  # the segment [0, length], for RViz
            # a URDF cylinder runs along its z: turned onto the segment
            d = np.asarray(link.segment)
            rpy = (0.0, math.acos(max(-1.0, min(1.0, float(d[2])))), math.atan2(d[1], d[0]))
            for kind in ("visual", "collision"):
                shape = ET.SubElement(body, kind)
                ET.SubElement(shape, "origin", xyz=_numbers(0.5 * link.length * d),
                              rpy=_numbers(rpy))
                geometry = ET.SubElement(shape, "geometry")
                ET.SubElement(geometry, "cylinder", radius=repr(float(link.radius)),
                              length=repr(float(link.length)))
        parent = name
    tip = ET.SubElement(robot, "joint", name="tip_joint", type="fixed")
    ET.SubElement(tip, "parent", link=parent)
    ET.SubElement(tip, "child", link=TIP_LINK)
    last = desc.links[-1]
    ET.SubElement(tip, "origin", xyz=_numbers(last.length * np.asarray(last.segment)),
                  rpy="0.0 0.0 0.0")
    ET.SubElement(robot, "link", name=TIP_LINK)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def paper_description_of(p: paper_arm.ArmParams) -> ArmDescription:
    """The paper case's arm of parameters ``p`` as a description (MODEL.md 4), for its URDF:
    the rigid links of Table 1 at p's base (the water's terms are the defaults')."""
    def scalar(name: str) -> float:
        value = np.asarray(getattr(p, name), dtype=np.float64)
        if value.shape != ():
            raise ValueError(f"{name}: one arm's parameters, not a batch")
        return float(value)
    desc = paper_description()
    link1, link2 = (dataclasses.replace(
        link, length=scalar(f"L{i}"), radius=scalar(f"r{i}"), mass=scalar(f"m{i}"),
        centroid=(scalar(f"Lc{i}"), 0.0, 0.0), inertia=(0.0, scalar(f"I{i}"), scalar(f"I{i}")))
        for i, link in enumerate(desc.links, start=1))
    link2 = dataclasses.replace(link2, origin=(scalar("L1"), 0.0, 0.0))
    x, y, z = (float(v) for v in np.asarray(p.base))
    return dataclasses.replace(desc, links=(link1, link2), base=(x, y, z))


def description_from_urdf(urdf_xml: str, hydro: Mapping[str, Any] | None = None,
                          where: str = "URDF") -> ArmDescription:
    """The :class:`ArmDescription` of a URDF (a serial chain of revolute or continuous
    joints; fixed joints merged into their parent) and a hydrodynamics mapping.

    ``hydro``: the arm-level fields of :data:`ARM_FIELDS` (``base`` is where the URDF's
    root link is: the world origin for a root named ``world``), and ``links``: a mapping
    from URDF link name to the fields of :class:`Link` that a URDF does not hold
    (added_mass, added_inertia, volume, buoyancy_centre, drag, drag_point, length,
    segment, radius, coulomb, viscous, scale_joint).
    From the URDF: the joints' names and limits (position for a revolute joint,
    velocity and effort where not 0), each link's segment: from its joint to the next
    joint (for the last link, to the farthest frame fixed to it), its direction the
    ``segment`` and its distance the ``length`` unless the hydrodynamics file gives
    them; friction from the joint's ``<dynamics friction damping>``. The description
    keeps the URDF's text (``source_urdf``). ValueError naming ``where``, the joint or
    the link.
    """
    import pinocchio as pin  # here only: the parser (slow to import, and only for URDF)

    hydro = dict(hydro or {})
    per_link = hydro.pop("links", None) or {}
    unknown = set(hydro) - set(ARM_FIELDS) - {"urdf", "name"}
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; known: "
                         f"{sorted((*ARM_FIELDS, 'name', 'urdf', 'links'))}")
    if not isinstance(per_link, Mapping):
        raise ValueError(f"{where}: links must be a mapping from URDF link name to fields")
    try:
        model = pin.buildModelFromXML(urdf_xml)
    except (RuntimeError, ValueError) as err:
        raise ValueError(f"{where}: not a URDF Pinocchio can read: {err}") from None
    if model.njoints < 2:
        raise ValueError(f"{where}: no revolute or continuous joint")
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in _REVOLUTE:
            raise ValueError(f"{where}: joint {model.names[j]!r} is "
                             f"{kind.removeprefix('JointModel')}: only revolute and continuous "
                             f"joints (and fixed ones, merged into their parent) are supported")
        if model.parents[j] != j - 1:
            raise ValueError(f"{where}: joint {model.names[j]!r} branches off joint "
                             f"{model.names[model.parents[j]]!r}: only a serial chain is "
                             f"supported")
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    child = _child_links(model, pin)
    ends = segment_ends(model, pin)
    known_links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    stray = set(per_link) - set(child)
    if stray:
        hint = " (fixed to a moving link: give its terms on that link)" if stray & known_links \
            else ""
        raise ValueError(f"{where}: links {sorted(stray)} are not links that a joint turns"
                         f"{hint}; those are {list(child)}")
    links = []
    for j in range(1, model.njoints):
        name = child[j - 1]
        inertia = model.inertias[j]
        placement = model.jointPlacements[j]
        axis = np.asarray(data.joints[j].S).ravel()[3:]  # (linear, angular): the angular part
        i3 = np.asarray(inertia.inertia)
        values: dict[str, Any] = {
            "name": name, "joint": model.names[j], "mass": float(inertia.mass),
            "centroid": _plain(inertia.lever),
            "inertia": _plain((i3[0, 0], i3[1, 1], i3[2, 2], i3[0, 1], i3[0, 2], i3[1, 2])),
            "origin": _plain(placement.translation),
            "rpy": _plain(pin.rpy.matrixToRpy(placement.rotation)),
            "axis": _plain(axis),
            "coulomb": float(model.friction[model.joints[j].idx_v]),
            "viscous": float(model.damping[model.joints[j].idx_v]),
            **_joint_limits(model, j, where),
        }
        end = ends[j - 1]
        length = float(np.linalg.norm(end))
        if length > 0.0:
            values["length"] = length
            values["segment"] = _plain(end / length)
        raw = per_link.get(name, {})
        if not isinstance(raw, Mapping):
            raise ValueError(f"{where}: links.{name} must be a mapping, got {raw!r}")
        given = set(raw) & set(URDF_FIELDS)
        if given:
            raise ValueError(f"{where}: links.{name}: {sorted(given)} come from the URDF")
        try:
            values.update(_coerce(Link, raw, f"links.{name}"))
            links.append(Link(**values))
            if "length" not in values:
                raise ValueError(f"link {name!r}: no length: give it in the hydrodynamics "
                                 f"file (nothing is fixed beyond the last joint)")
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
    arm = {k: v for k, v in hydro.items() if k in ARM_FIELDS}
    if model.frames[1].name == ROOT_LINK:  # a URDF rooted at "world" says where it is
        for key in ("base", "base_rpy"):
            if any(float(v) != 0.0 for v in arm.get(key, ())):
                raise ValueError(f"{where}: its root link is named {ROOT_LINK!r}, the world "
                                 f"itself: {key} must be 0 (or rename the root)")
        arm.setdefault("base", [0.0, 0.0, 0.0])
    try:
        return ArmDescription(links=tuple(links), source_urdf=urdf_xml, **{
            "name": str(hydro.get("name", model.name)),
            **_coerce(ArmDescription, arm, "arm")})
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None


def _joint_limits(model: Any, j: int, where: str) -> dict[str, Any]:
    """The limits of Pinocchio's joint j as :class:`Link` fields: position limits of a
    revolute joint (a continuous one has none), velocity and effort where finite and not
    0 (URDF's <limit> must carry both, and 0 is how a file leaves one out)."""
    joint = model.joints[j]
    out: dict[str, Any] = {}
    if joint.nq == 1:
        lower = float(model.lowerPositionLimit[joint.idx_q])
        upper = float(model.upperPositionLimit[joint.idx_q])
        if not lower < upper:
            raise ValueError(f"{where}: joint {model.names[j]!r} is revolute with limits "
                             f"lower {lower:g} >= upper {upper:g} rad: give its range, or make "
                             f"it continuous")
        out["position_limits"] = (lower, upper)
    for key, values in (("velocity_limit", model.velocityLimit),
                        ("effort_limit", model.effortLimit)):
        value = float(values[joint.idx_v])
        if math.isfinite(value) and value > 0.0:
            out[key] = value
    return out


def _plain(values: Any) -> tuple[float, ...]:
    """Python floats, -0.0 as 0.0 (the description's YAML reads back equal)."""
    return tuple(float(v) + 0.0 for v in values)


def _child_links(model: Any, pin: Any) -> list[str]:
    """The link each joint turns: the body frame placed right on the joint's frame."""
    out = []
    for j in range(1, model.njoints):
        joint_frame = model.getFrameId(model.names[j], pin.FrameType.JOINT)
        bodies = [f.name for f in model.frames
                  if f.type == pin.FrameType.BODY and f.parentFrame == joint_frame]
        out.append(bodies[0])
    return out


def segment_ends(model: Any, pin: Any) -> list[Any]:
    """Where each link's segment ends in its joint's frame: the next joint; for the last,
    the farthest frame fixed to it (a tool or tip frame; (0, 0, 0): none)."""
    out = [np.asarray(model.jointPlacements[j + 1].translation)
           for j in range(1, model.njoints - 1)]
    last = model.njoints - 1
    tips = [np.asarray(f.placement.translation) for f in model.frames
            if f.parentJoint == last and f.type == pin.FrameType.FIXED_JOINT]
    out.append(max(tips, key=lambda t: float(np.linalg.norm(t)), default=np.zeros(3)))
    return out
