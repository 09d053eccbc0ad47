"""The live 3D scene of the arm as plain marker data: pure numpy, no ROS.

One :class:`Marker` per thing RViz or Foxglove draws, in the ``world`` frame (z up, the
surface at z = 0), with the fields and type numbers of visualization_msgs/Marker, so that
the viz node (uw_arm_sim.viz.node) only copies them into messages and the Foxglove bridge
(uw_arm_sim.viz.live) into its scene primitives.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from uw_arm_sim.model.sea import OceanParams
from uw_arm_sim.viz import scene
from uw_arm_sim.viz.scene import Array

FRAME = "world"
#: visualization_msgs/Marker types used here
ARROW, SPHERE_LIST, CYLINDER, LINE_STRIP, TRIANGLE_LIST = 0, 7, 3, 4, 11

LINK_COLOR = (0.95, 0.55, 0.1, 1.0)
JOINT_COLOR = (0.1, 0.1, 0.1, 1.0)
PATH_COLOR = (0.3, 0.3, 0.3, 0.9)
TRAIL_COLOR = (0.1, 0.4, 0.9, 0.9)
WATER_COLOR = (0.85, 0.1, 0.1, 1.0)
SURFACE_COLOR = (0.2, 0.5, 0.9, 0.35)


@dataclass(frozen=True)
class Marker:
    """One visualization_msgs/Marker's content (SI units, ``FRAME``)."""

    ns: str
    id: int
    type: int
    position: Array = field(default_factory=lambda: np.zeros(3))  #: m
    orientation: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: Array = field(default_factory=lambda: np.ones(3))  #: m
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)  #: r, g, b, a
    points: Array = field(default_factory=lambda: np.zeros((0, 3)))  #: m


def quaternion_z_to(d: ArrayLike) -> Array:
    """(x, y, z, w) of the shortest rotation taking +z onto the direction ``d``."""
    u = np.asarray(d, dtype=np.float64)
    norm = float(np.linalg.norm(u))
    if norm == 0.0:
        return np.array([0.0, 0.0, 0.0, 1.0])
    u = u / norm
    if u[2] < -1.0 + 1e-12:  # opposite: half a turn about x
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = np.array([-u[1], u[0], 0.0, 1.0 + u[2]])  # (z x u, 1 + z.u), normalized
    return q / np.linalg.norm(q)


def link_markers(q: ArrayLike, arm: scene.Arm) -> list[Marker]:
    """A cylinder of each link's radius along its segment, and the joints and tip as
    spheres (``joints``: the points are :func:`uw_arm_sim.viz.scene.joint_points`)."""
    start, end = scene.link_segments(q, arm)
    out = []
    for i, (a, b, r) in enumerate(zip(start, end, arm.radius, strict=True)):
        out.append(Marker("links", i, CYLINDER, position=0.5 * (a + b),
                          orientation=quaternion_z_to(b - a),
                          scale=np.array([2 * r, 2 * r, float(np.linalg.norm(b - a))]),
                          color=LINK_COLOR))
    size = 2.4 * float(np.max(arm.radius))
    out.append(Marker("joints", 0, SPHERE_LIST, scale=np.full(3, size), color=JOINT_COLOR,
                      points=scene.joint_points(q, arm)))
    return out


def path_marker(ns: str, points: ArrayLike, width: float,
                color: tuple[float, float, float, float]) -> Marker:
    """A line through ``points`` (m, 3)."""
    return Marker(ns, 0, LINE_STRIP, scale=np.array([width, 0.0, 0.0]), color=color,
                  points=np.asarray(points, dtype=np.float64).reshape(-1, 3))


def water_markers(points: ArrayLike, velocity: ArrayLike, arrow_scale: float) -> list[Marker]:
    """An arrow at each hydro point along the water's velocity there, ``arrow_scale``
    m per m/s long."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(velocity, dtype=np.float64).reshape(-1, 3)
    width = 0.01 * max(arrow_scale, 1e-3)
    return [Marker("water", i, ARROW, scale=np.array([width, 2 * width, 3 * width]),
                   color=WATER_COLOR, points=np.stack((a, a + arrow_scale * u)))
            for i, (a, u) in enumerate(zip(p, v, strict=True))]


def surface_marker(centre: ArrayLike, half_width: float, t: float, ocean: OceanParams,
                   n: int = 9) -> Marker:
    """The surface patch about ``centre``'s x, y at sim time t, as triangles."""
    x, y, z = scene.surface_patch(centre, half_width, t, ocean, n)
    grid = np.stack((x, y, z), axis=-1)
    a, b = grid[:-1, :-1], grid[1:, :-1]
    c, d = grid[1:, 1:], grid[:-1, 1:]
    triangles = np.stack((a, b, c, a, c, d), axis=-2).reshape(-1, 3)
    return Marker("surface", 0, TRIANGLE_LIST, color=SURFACE_COLOR, points=triangles)


def arrow_scale(arm: scene.Arm, speed: float) -> float:
    """Arrow length per unit water speed, m per m/s: ``speed`` is drawn a third of the
    arm's reach long."""
    return arm.reach / (3.0 * speed) if speed > 0.0 else 0.0


def scene_markers(q: ArrayLike, arm: scene.Arm, t: float, ocean: OceanParams, *,
                  desired_path: ArrayLike | None = None, trail: ArrayLike | None = None,
                  water: tuple[Array, Array] | None = None,
                  water_scale: float = 0.0) -> list[Marker]:
    """Everything drawn at one instant: links and joints at q, the desired end-effector
    path and the actual trail (if given), the water arrows (points, velocity) and the
    surface over twice the reach about the base."""
    out = link_markers(q, arm)
    width = 0.2 * float(np.min(arm.radius)) if np.min(arm.radius) > 0 else 0.005
    if desired_path is not None:
        out.append(path_marker("desired_path", desired_path, width, PATH_COLOR))
    if trail is not None:
        out.append(path_marker("trail", trail, width, TRAIL_COLOR))
    if water is not None and water_scale > 0.0:
        out += water_markers(*water, water_scale)
    out.append(surface_marker(arm.model.base, 1.2 * arm.reach, t, ocean))
    return out
