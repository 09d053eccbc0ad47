"""What a view of a run draws, from its recorded arrays alone: pure numpy, no ROS.

World frame as the ocean's (uw_ocean_env.ocean): z up, the free surface at z = 0. The arm
is that of the run's /plant/arm_description, or the paper case's (Table 1) for a bag
without one, as uw_arm_sim.experiment.figures takes it. Used by the animation
(uw_arm_sim.viz.animation), the live markers (uw_arm_sim.viz.markers) and the Foxglove
bridge (uw_arm_sim.viz.live).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uw_arm_controller import law, nlink
from uw_arm_sim.model import dynamics
from uw_arm_sim.model.arm import ArmDescription, ArmModel, model_from_description
from uw_arm_sim.model.arm_files import description_from_yaml, reach
from uw_arm_sim.model.config import coerce_fields
from uw_arm_sim.model.paper_arm import PAPER_ARM
from uw_arm_sim.model.sea import OceanParams, angular_frequency, wave_number
from uw_arm_sim.model.urdf import paper_description_of
from uw_ocean_env import ocean

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Arm:
    """An arm as drawn: its model, each link's radius and segment length (m)."""

    model: ArmModel
    radius: Array  #: (n,)
    length: Array  #: (n,)
    reach: float  #: a bound on any point's distance from the base, m


def arm_of(desc: ArmDescription) -> Arm:
    return Arm(model_from_description(desc),
               np.array([link.radius for link in desc.links], dtype=np.float64),
               np.array([link.length for link in desc.links], dtype=np.float64), reach(desc))


@functools.lru_cache(maxsize=8)
def _arm_of_yaml(text: str) -> Arm:
    return arm_of(description_from_yaml(text))


def run_arm(arrays: Mapping[str, Any]) -> Arm:
    """The run's arm: its recorded description, else the paper case's."""
    if "arm_description" in arrays:
        return _arm_of_yaml(str(arrays["arm_description"]))
    if "q" in arrays and np.shape(arrays["q"])[-1] != 2:
        raise ValueError(f"run of {np.shape(arrays['q'])[-1]} joints has no "
                         "/plant/arm_description: its arm is unknown")
    return arm_of(paper_description_of(PAPER_ARM))


def link_segments(q: ArrayLike, arm: Arm) -> tuple[Array, Array]:
    """(start, end) of each link's segment in the world, m, each (..., n, 3): from its
    joint along its segment direction for its length."""
    fr = dynamics.frames(q, arm.model)
    end = fr.origin + fr.rotation[..., :, 0] * arm.length[:, None]
    return fr.origin, end


def joint_points(q: ArrayLike, arm: Arm) -> Array:
    """The joints' positions and the end effector, (..., n + 1, 3), m: what a view marks."""
    start, end = link_segments(q, arm)
    return np.concatenate((start, end[..., -1:, :]), axis=-2)


def end_effector(q: ArrayLike, arm: Arm) -> Array:
    """(..., 3), m."""
    return link_segments(q, arm)[1][..., -1, :]


def world_axes(q: ArrayLike, arm: Arm) -> Array:
    """Each joint's axis in the world, (..., n, 3)."""
    return dynamics.frames(q, arm.model).screw[..., :, :3]


def view_plane(q: ArrayLike, arm: Arm, tol: float = 1e-9) -> Array | None:
    """(2, 3) orthonormal axes of the plane the arm moves in over the steps ``q``
    (..., n), seen along its joints' common axis: x, y for a vertical axis, else a
    horizontal axis and z; None when the axes are not all parallel (a 3D arm)."""
    axes = world_axes(q, arm).reshape(-1, 3)
    normal = axes[0]
    if np.max(np.linalg.norm(np.cross(axes, normal), axis=-1)) > tol:
        return None
    if abs(normal[2]) > 1.0 - tol:
        return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    across = np.cross(normal, [0.0, 0.0, 1.0])
    across /= np.linalg.norm(across)
    if across[np.argmax(np.abs(across))] < 0.0:
        across = -across
    up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    return np.stack((across, up / np.linalg.norm(up)))


def parameter_value(value: Any) -> Any:
    """The Python value of an rcl_interfaces/ParameterValue (rclpy's or rosbags')."""
    kind = int(value.type)
    fields = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
              6: "bool_array_value", 7: "integer_array_value", 8: "double_array_value",
              9: "string_array_value"}
    if kind not in fields:
        return None
    got = getattr(value, fields[kind])
    return list(got) if kind >= 6 else got


def apply_parameter_event(values: dict[str, Any], event: Any, node: str = "ocean") -> None:
    """Update ``values`` (name -> value) of node ``node`` from a ParameterEvent."""
    if event.node.rsplit("/", 1)[-1] != node:
        return
    for param in (*event.new_parameters, *event.changed_parameters):
        got = parameter_value(param.value)
        if got is not None:
            values[param.name] = got


def ocean_of(values: Mapping[str, Any]) -> OceanParams:
    """The ocean of the ocean node's parameters (name -> value); missing ones default."""
    return coerce_fields(OceanParams, dict(values))


def water_at(q: ArrayLike, arm: Arm, t: float, p: OceanParams) -> tuple[Array, Array]:
    """(points, velocity) the ocean gives the plant at (q, t): the arm's hydro points
    (P, 3), m, and current + wave there (P, 3), m/s; a Gauss-Markov current as its mean."""
    points = dynamics.hydro_points(q, arm.model)
    return points, ocean.current_velocity(points, t, p) + ocean.wave_velocity(points, t, p)


def desired_joints(t: ArrayLike, arm: Arm, described: bool,
                   controller: Mapping[str, Any]) -> Array | None:
    """qd at the times t (..., n), rad: the paper law's trajectory for the paper case (no
    arm description), else the n-link law's of the controller node's parameters (name ->
    value); None while those are unknown."""
    if not described:
        return law.desired_trajectory(t)[0]
    fields = [f.name for f in dataclasses.fields(nlink.NLinkControllerParams)]
    if not all(name in controller for name in ("K", "K_D", "amplitude")):
        return None
    got: dict[str, Any] = {
        name: tuple(float(v) for v in controller[name])
        if isinstance(controller[name], list) else controller[name]
        for name in fields if name in controller}
    try:
        params = nlink.NLinkControllerParams(**got)
    except (TypeError, ValueError):
        return None
    if np.shape(params.K)[-1] != arm.model.dof:
        return None
    return nlink.desired_trajectory(t, params)[0]


def surface_elevation(x: ArrayLike, y: ArrayLike, t: float, p: OceanParams) -> Array:
    """eta = xi_a cos(k (x cos h + y sin h) - omega t), m: the surface of the Airy wave
    whose velocity the ocean gives (eq. 9)."""
    k, omega = float(wave_number(p)), float(angular_frequency(p))
    heading = float(p.wave_heading)
    along = np.asarray(x) * np.cos(heading) + np.asarray(y) * np.sin(heading)
    return float(p.wave_amplitude) * np.cos(k * along - omega * t)


def surface_patch(centre: ArrayLike, half_width: float, t: float, p: OceanParams,
                  n: int = 9) -> tuple[Array, Array, Array]:
    """(X, Y, Z) of an n x n grid of the surface over the square about ``centre``'s x, y."""
    c = np.asarray(centre, dtype=np.float64)
    s = np.linspace(-half_width, half_width, n)
    x, y = np.meshgrid(c[0] + s, c[1] + s, indexing="ij")
    return x, y, surface_elevation(x, y, t, p)


def water_velocity(arrays: Mapping[str, Any], k: int) -> tuple[Array, Array] | None:
    """(points, velocity) at step k: the hydro points (P, 3) and current + wave there
    (P, 3), m and m/s; None if the bag lacks them."""
    if not all(key in arrays and len(arrays[key]) > k for key in ("hydro_points", "current",
                                                                  "wave")):
        return None
    return np.asarray(arrays["hydro_points"][k]), \
        np.asarray(arrays["current"][k]) + np.asarray(arrays["wave"][k])


def max_water_speed(arrays: Mapping[str, Any]) -> float:
    """The largest |current + wave| at any hydro point and step, m/s (0 without them)."""
    if not all(key in arrays for key in ("current", "wave")):
        return 0.0
    n = min(len(arrays["current"]), len(arrays["wave"]))
    if n == 0:
        return 0.0
    speed = np.linalg.norm(arrays["current"][:n] + arrays["wave"][:n], axis=-1)
    return float(np.nanmax(speed)) if np.isfinite(speed).any() else 0.0


def steps_at(t: Array, times: ArrayLike) -> NDArray[np.int64]:
    """The last step at or before each time (the first step before the run starts)."""
    return np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)


def desired_steps(arrays: Mapping[str, Any], k: int) -> int | None:
    """The row of the desired joint states answering step k's state (by its stamp)."""
    td = arrays.get("t_desired")
    if td is None or not len(td):
        return None
    j = int(np.searchsorted(td, arrays["t"][k], side="left"))
    return j if j < len(td) and abs(td[j] - arrays["t"][k]) < 1e-9 else None
