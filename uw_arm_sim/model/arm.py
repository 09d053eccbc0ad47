"""A serial undersea arm as data: the description, and the arrays built from it.

Pure numpy (a description comes from a plain mapping; ``uw_arm_sim.model.arm_files`` reads
YAML). Each link carries its joint (revolute, any axis, placed in the parent link's
frame), its rigid body, its added mass and inertia (eq. 5), its displaced volume
(buoyancy, eq. 4), its drag coefficient (eq. 11) and its joint's friction (eq. 8).

Link frame i: origin on joint i's axis; the link's geometry is the segment from 0 to
``length`` along its unit ``segment`` direction (+x unless said; drag, strip theory and
the end effector use that segment). Frame i = frame i-1 * origin_i * rpy_i *
Rot(axis_i, q_i); frame 0 is the base. The model's arrays are in each link's *segment
frame*, the link frame turned by a constant rotation that takes +x onto ``segment``
(the identity for a +x link, so such an arm's numbers are those of the link frame).

:class:`ArmModel` holds the constant arrays that the dynamics use (Pinocchio's
model/data split: the model is built once, the state is passed in).
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Vec3 = tuple[float, float, float]

HYDRO_MODELS = ("lumped", "strip")


@dataclass(frozen=True)
class Link:
    """One link and the joint that turns it; SI units, link axes unless said."""

    name: str = "link"
    length: float = 0.5  #: m, the segment [0, length] along ``segment``
    radius: float = 0.05  #: m
    mass: float = 1.0  #: kg
    centroid: Vec3 = (0.25, 0.0, 0.0)  #: centre of mass, m
    #: kg m^2 about the centroid: (Ixx, Iyy, Izz) or (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)
    inertia: tuple[float, ...] = (0.0, 0.01, 0.01)
    origin: Vec3 = (0.0, 0.0, 0.0)  #: joint position in the parent frame, m
    rpy: Vec3 = (0.0, 0.0, 0.0)  #: joint frame's roll, pitch, yaw in the parent frame, rad
    axis: Vec3 = (0.0, 0.0, 1.0)  #: joint axis in the joint frame (unit)
    added_mass: Vec3 = (0.0, 0.0, 0.0)  #: translational, at the centroid, kg (eq. 5)
    added_inertia: Vec3 = (0.0, 0.0, 0.0)  #: about the centroid, kg m^2 (eq. 5)
    volume: float = 0.0  #: displaced volume, m^3 (eq. 4)
    buoyancy_centre: Vec3 | None = None  #: m; None: the centroid
    drag: float = 0.0  #: b, N s^2/m^2: force -b v|v| on the cross-flow (eq. 11)
    drag_point: Vec3 | None = None  #: lumped drag acts here, m; None: the centroid
    coulomb: float = 0.0  #: joint friction c of (8), N m
    viscous: float = 0.0  #: joint friction v of (8), N m s/rad
    #: 0: none. j: added mass and inertia times cos q_j, drag times |cos q_j|
    #: (the paper case's configuration-dependent link 2, MODEL.md 4).
    scale_joint: int = 0
    #: the link's segment direction in its frame (unit): the geometry, drag and tip lie on it
    segment: Vec3 = (1.0, 0.0, 0.0)
    joint: str = ""  #: the joint's name (/joint_states); "": joint<i> for the i-th link
    #: rad, (lower, upper) of the joint's position; None: unlimited (continuous)
    position_limits: tuple[float, float] | None = None
    velocity_limit: float | None = None  #: rad/s, |dq| the joint is rated for; None: none
    effort_limit: float | None = None  #: N m, |tau| the joint can apply; None: unlimited

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ValueError(f"link name must be a string, got {self.name!r}")
        if not isinstance(self.joint, str):
            raise ValueError(f"link {self.name!r}: joint must be a name, got {self.joint!r}")
        for name in ("length", "mass"):
            _check(self, name, positive=True)
        for name in ("radius", "volume", "drag", "coulomb", "viscous"):
            _check(self, name, positive=False)
        for name in ("centroid", "origin", "rpy", "axis", "added_mass", "added_inertia"):
            _check_vector(self, name, 3)
        for name in ("buoyancy_centre", "drag_point"):
            if getattr(self, name) is not None:
                _check_vector(self, name, 3)
        if len(self.inertia) not in (3, 6):
            raise ValueError(f"link {self.name!r}: inertia must have 3 or 6 numbers, "
                             f"got {self.inertia!r}")
        _check_vector(self, "inertia", len(self.inertia))
        if np.any(np.linalg.eigvalsh(inertia_matrix(self.inertia)) < -1e-12):
            raise ValueError(f"link {self.name!r}: inertia is not positive semi-definite")
        if not math.isclose(float(np.linalg.norm(self.axis)), 1.0, rel_tol=1e-9):
            raise ValueError(f"link {self.name!r}: axis must be a unit vector, got {self.axis!r}")
        if any(v < 0.0 for v in self.added_mass + self.added_inertia):
            raise ValueError(f"link {self.name!r}: added mass and inertia must be >= 0")
        _check_vector(self, "segment", 3)
        if not math.isclose(float(np.linalg.norm(self.segment)), 1.0, rel_tol=1e-9):
            raise ValueError(f"link {self.name!r}: segment must be a unit vector, "
                             f"got {self.segment!r}")
        if self.position_limits is not None:
            _check_vector(self, "position_limits", 2)
            if not self.position_limits[0] < self.position_limits[1]:
                raise ValueError(f"link {self.name!r}: position_limits must be [lower, upper] "
                                 f"with lower < upper, got {list(self.position_limits)}")
        for name in ("velocity_limit", "effort_limit"):
            if getattr(self, name) is not None:
                _check(self, name, positive=True)


@dataclass(frozen=True)
class ArmDescription:
    """A serial arm of revolute joints, its base and the water it is in."""

    name: str = "arm"
    links: tuple[Link, ...] = field(default_factory=lambda: (Link(),))
    base: Vec3 = (0.0, 0.0, -5.0)  #: world position of frame 0, m
    base_rpy: Vec3 = (0.0, 0.0, 0.0)  #: rad
    gravity: Vec3 = (0.0, 0.0, -9.8)  #: m/s^2
    fluid_density: float = 1025.0  #: rho, kg/m^3 (buoyancy)
    hydro_model: str = "lumped"  #: "lumped" at one point per link, or "strip"
    strip_points: int = 5  #: Gauss-Legendre points per link in the strip model
    coulomb_velocity: float = 0.05  #: rad/s: sgn(dq) of (8) is tanh(dq / this)
    joint_stops: bool = False  #: the joints' position_limits stop the plant's joints
    #: the URDF the arm was read from, as given ("": an arm file): the plant publishes it
    source_urdf: str = ""

    def __post_init__(self) -> None:
        if not self.links:
            raise ValueError("an arm needs at least one link")
        if not isinstance(self.joint_stops, bool):
            raise ValueError(f"joint_stops must be true or false, got {self.joint_stops!r}")
        if self.hydro_model not in HYDRO_MODELS:
            raise ValueError(f"hydro_model must be one of {HYDRO_MODELS}, "
                             f"got {self.hydro_model!r}")
        if not (_is_integer(self.strip_points) and 1 <= self.strip_points <= 32):
            raise ValueError(f"strip_points must be an integer in [1, 32], "
                             f"got {self.strip_points!r}")
        for name in ("base", "base_rpy", "gravity"):
            _check_vector(self, name, 3)
        for name in ("fluid_density", "coulomb_velocity"):
            _check(self, name, positive=name == "coulomb_velocity")
        for i, link in enumerate(self.links):
            if not (_is_integer(link.scale_joint) and 0 <= link.scale_joint <= len(self.links)):
                raise ValueError(f"link {i + 1} ({link.name!r}): scale_joint must be 0 or a "
                                 f"joint 1..{len(self.links)}, got {link.scale_joint}")
        names = self.joint_names
        for name in names:
            if not name or any(c.isspace() or c in ",<>&\"'" for c in name):
                raise ValueError(f"joint name {name!r}: a joint needs a name without spaces, "
                                 f"commas or XML's special characters")
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ValueError(f"joint names {repeated} are given to more than one joint")

    @property
    def dof(self) -> int:
        return len(self.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' names, base first (/joint_states): ``joint`` or joint1..jointn."""
        return tuple(link.joint or f"joint{i + 1}" for i, link in enumerate(self.links))


def _check(obj: Any, name: str, positive: bool) -> None:
    value = getattr(obj, name)
    where = f"link {obj.name!r}: " if isinstance(obj, Link) else ""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) \
            or (value <= 0.0 if positive else value < 0.0):
        raise ValueError(f"{where}{name} must be a finite number {'> 0' if positive else '>= 0'}, "
                         f"got {value!r}")


def _is_number(value: Any) -> bool:
    """A real number, not a bool (numpy scalars included)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _is_integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def _check_vector(obj: Any, name: str, size: int) -> None:
    value = getattr(obj, name)
    where = f"link {obj.name!r}: " if isinstance(obj, Link) else ""
    if isinstance(value, str) or not hasattr(value, "__len__") or len(value) != size \
            or not all(_is_number(v) and math.isfinite(v) for v in value):
        raise ValueError(f"{where}{name} must be {size} finite numbers, got {value!r}")


# -- a description from a mapping (YAML, ROS parameters) ----------------------------------


#: Fields that are a number or None (the others with a None default are vectors).
_OPTIONAL_NUMBERS = ("velocity_limit", "effort_limit")

#: Fields an arm file may leave out, and its YAML leaves out at their defaults (an arm
#: written before they were read back to the same text).
_OMITTED_AT_DEFAULT = ("segment", "joint", "position_limits", "velocity_limit",
                       "effort_limit", "joint_stops", "source_urdf")


def _coerce(cls: type, values: Mapping[str, Any], where: str) -> dict[str, Any]:
    known = {f.name: f for f in fields(cls)}
    unknown = set(values) - set(known)
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; known: {sorted(known)}")
    out: dict[str, Any] = {}
    for name, value in values.items():
        default = getattr(cls(), name)
        optional = default is None
        if value is None and optional:
            out[name] = None
            continue
        if name in _OPTIONAL_NUMBERS:
            if not _is_number(value):
                raise ValueError(f"{where}: {name} must be a number, got {value!r}")
            out[name] = float(value)
        elif optional or isinstance(default, tuple):
            if not isinstance(value, Sequence) or isinstance(value, str) \
                    or not all(_is_number(v) for v in value):
                raise ValueError(f"{where}: {name} must be a list of numbers, got {value!r}")
            out[name] = tuple(float(v) for v in value)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"{where}: {name} must be true or false, got {value!r}")
            out[name] = value
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ValueError(f"{where}: {name} must be a string, got {value!r}")
            out[name] = value
        elif isinstance(default, int):
            if not _is_integer(value):
                raise ValueError(f"{where}: {name} must be an integer, got {value!r}")
            out[name] = int(value)
        elif not _is_number(value):
            raise ValueError(f"{where}: {name} must be a number, got {value!r}")
        else:
            out[name] = float(value)
    return out


def description_from_dict(data: Mapping[str, Any]) -> ArmDescription:
    """An :class:`ArmDescription` from a mapping (a ``links`` list of link mappings)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"an arm description must be a mapping, got {type(data).__name__}")
    body = dict(data)
    raw_links = body.pop("links", None)
    if not isinstance(raw_links, list) or not raw_links:
        raise ValueError("an arm description needs a non-empty 'links' list")
    links = []
    for i, raw in enumerate(raw_links):
        if not isinstance(raw, Mapping):
            raise ValueError(f"links[{i}] must be a mapping, got {raw!r}")
        values = _coerce(Link, raw, f"links[{i}]")
        values.setdefault("name", f"link{i + 1}")
        try:
            links.append(Link(**values))
        except ValueError as err:
            raise ValueError(f"links[{i}]: {err}") from None
    return ArmDescription(links=tuple(links), **_coerce(ArmDescription, body, "arm"))


def description_to_dict(desc: ArmDescription) -> dict[str, Any]:
    """The mapping that :func:`description_from_dict` reads back to ``desc``."""
    def plain(value: Any) -> Any:  # plain Python numbers (YAML, ROS parameters)
        if isinstance(value, tuple):
            return [float(v) for v in value]
        if _is_integer(value):
            return int(value)
        return float(value) if isinstance(value, float) else value
    def kept(obj: Any, f: Any) -> bool:
        return f.name not in _OMITTED_AT_DEFAULT or getattr(obj, f.name) != f.default
    out: dict[str, Any] = {f.name: plain(getattr(desc, f.name)) for f in fields(desc)
                           if f.name != "links" and kept(desc, f)}
    out["links"] = [{f.name: plain(getattr(link, f.name)) for f in fields(link)
                     if kept(link, f)} for link in desc.links]
    return out


# -- the model: constant arrays ------------------------------------------------------------


def skew(v: Array) -> Array:
    """[v]x, the cross-product matrix, (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape + (3,))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def cross3(a: Array, b: Array) -> Array:
    """a x b over the last axis; np.cross's axis handling costs ten times the arithmetic."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def rotation_rpy(rpy: Sequence[float]) -> Array:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's convention), (3, 3)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def inertia_matrix(values: Sequence[float]) -> Array:
    """3x3 inertia from (Ixx, Iyy, Izz) or (Ixx, Iyy, Izz, Ixy, Ixz, Iyz), kg m^2."""
    ixx, iyy, izz = values[:3]
    ixy, ixz, iyz = values[3:] if len(values) == 6 else (0.0, 0.0, 0.0)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=np.float64)


def spatial_at(point: Array, rotational: Array, translational: Array) -> Array:
    """The 6x6 inertia, ordered (angular, linear) about the frame origin, of a body whose
    inertia about ``point`` (link axes) is blockdiag(rotational, translational)."""
    shift = np.eye(6)
    shift[3:, :3] = -skew(point)  # v_point = v_origin + w x point
    centre = np.zeros((6, 6))
    centre[:3, :3], centre[3:, 3:] = rotational, translational
    return shift.T @ centre @ shift


def gauss_legendre(n: int, length: float) -> tuple[Array, Array]:
    """Points s in (0, length) and weights of the n-point Gauss-Legendre rule."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * length * (x + 1.0), 0.5 * length * w


@dataclass(frozen=True)
class ArmModel:
    """The arrays the dynamics need, built once from a description (n links, P_i points);
    "link axes" below are the link's segment frame (:func:`segment_rotation`)."""

    description: ArmDescription
    dof: int
    joint_rotation: Array  #: R of origin and rpy in the parent frame, (n, 3, 3)
    joint_origin: Array  #: (n, 3)
    axis: Array  #: joint axes in the link frames, (n, 3)
    base_rotation: Array  #: (3, 3)
    base: Array  #: (3,)
    rigid_inertia: Array  #: M_RB about the link origin, link axes, (n, 6, 6)
    added_inertia: Array  #: M_A about the link origin, link axes, (n, 6, 6)
    scale_joint: Array  #: 0-based joint of the cos scaling, -1 for none, (n,)
    weight: Array  #: generalized gravity less buoyancy data: (n, 4) = (m - rho V, ...)
    mass: Array  #: (n,)
    centroid: Array  #: (n, 3)
    buoyancy: Array  #: rho V, kg, (n,)
    buoyancy_centre: Array  #: (n, 3)
    gravity: Array  #: (3,)
    drag_points: tuple[Array, ...]  #: per link, (P_i, 3) in link axes
    drag_weights: tuple[Array, ...]  #: per link, b at each point, (P_i,)
    drag_unit: Array  #: each point's share of its link's b (1 lumped, w/L strip), (P,)
    coulomb: Array  #: (n,)
    viscous: Array  #: (n,)
    coulomb_velocity: float
    tip: Array  #: end effector in the last link's segment frame, (3,)
    link_of_point: Array = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: S_i: each link's segment frame in its link frame (link frame = frame S_i^T), (n, 3, 3)
    segment_rotation: Array = field(default_factory=lambda: np.zeros((0, 3, 3)))

    @property
    def n_points(self) -> int:
        return int(sum(len(p) for p in self.drag_points))


def segment_rotation(segment: Sequence[float]) -> Array | None:
    """S with S e_x = ``segment`` (unit): the segment frame in the link frame; None for
    +x itself (the segment frame is the link frame). The smallest rotation taking e_x
    onto the segment (Rodrigues about e_x x segment); for a segment with a negative x,
    a half turn about z first, then the smallest rotation from -e_x (well conditioned)."""
    if tuple(segment) == (1.0, 0.0, 0.0):
        return None
    d = np.asarray(segment, dtype=np.float64)
    # R = I + [k]x + [k]x^2 / (1 + e . d) takes the unit e onto d, k = e x d
    if d[0] >= 0.0:
        kx = skew(np.array([0.0, -d[2], d[1]]))
        return np.eye(3) + kx + (kx @ kx) / (1.0 + d[0])
    kx = skew(np.array([0.0, d[2], -d[1]]))  # e = -e_x
    return (np.eye(3) + kx + (kx @ kx) / (1.0 - d[0])) @ np.diag([-1.0, -1.0, 1.0])


def _vector_in(rotation: Array | None, v: Any) -> Array:
    """A link-frame vector in the segment frame, S^T v (v itself for no rotation)."""
    v = np.asarray(v, dtype=np.float64)
    return v if rotation is None else rotation.T @ v


def _inertia_in(rotation: Array | None, m: Array) -> Array:
    """A 6x6 inertia about the link origin from link axes to segment-frame axes."""
    if rotation is None:
        return m
    b = np.zeros((6, 6))
    b[:3, :3] = b[3:, 3:] = rotation
    return b.T @ m @ b


def model_from_description(desc: ArmDescription) -> ArmModel:
    """Build the :class:`ArmModel` of a description (strip theory if it says so), its
    arrays in each link's segment frame (:func:`segment_rotation`)."""
    n = desc.dof
    rotations = [segment_rotation(link.segment) for link in desc.links]
    rigid, added, points, weights, units = [], [], [], [], []
    for link, seg in zip(desc.links, rotations, strict=True):
        centroid = np.asarray(link.centroid, dtype=np.float64)
        rigid.append(_inertia_in(seg, spatial_at(centroid, inertia_matrix(link.inertia),
                                                 link.mass * np.eye(3))))
        lumped_added = spatial_at(centroid, np.diag(link.added_inertia),
                                  np.diag(link.added_mass))
        if desc.hydro_model == "strip":
            s, w = gauss_legendre(desc.strip_points, link.length)
            # the Gauss points on the segment, in the segment frame (along its x)
            strip = np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=-1)
            along = strip if seg is None else s[:, None] * np.asarray(link.segment)
            # Added mass along the link: the declared translational added mass, spread
            # uniformly over the length, at each Gauss point; the declared added inertia
            # is what the strips leave out (e.g. the axial part).
            density = np.diag(link.added_mass) / link.length
            a = spatial_at(centroid, np.diag(link.added_inertia), np.zeros((3, 3)))
            for s_g, w_g in zip(along, w, strict=True):
                a = a + w_g * spatial_at(s_g, np.zeros((3, 3)), density)
            added.append(_inertia_in(seg, a))
            points.append(strip)
            units.append(w / link.length)
            weights.append(link.drag * units[-1])
        else:
            added.append(_inertia_in(seg, lumped_added))
            point = link.drag_point if link.drag_point is not None else link.centroid
            points.append(np.asarray([point], dtype=np.float64) if seg is None
                          else _vector_in(seg, point)[None])
            units.append(np.ones(1))
            weights.append(np.array([link.drag]))
    mass = np.array([link.mass for link in desc.links])
    centroid = np.array([_vector_in(seg, link.centroid)
                         for link, seg in zip(desc.links, rotations, strict=True)])
    buoyancy = desc.fluid_density * np.array([link.volume for link in desc.links])
    b_centre = np.array([_vector_in(seg, link.buoyancy_centre
                                    if link.buoyancy_centre is not None else link.centroid)
                         for link, seg in zip(desc.links, rotations, strict=True)])
    weight = np.concatenate(((mass - buoyancy)[:, None],
                             mass[:, None] * centroid - buoyancy[:, None] * b_centre), axis=1)
    link_of_point = np.concatenate([np.full(len(p), i) for i, p in enumerate(points)])
    # frame i' = frame i S_i: the joint's rotation S_{i-1}^T R(rpy_i) S_i, its origin
    # S_{i-1}^T origin_i and its axis S_i^T axis_i (Rot(a, q) S = S Rot(S^T a, q))
    parents = [None, *rotations[:-1]]
    joint_rotation = []
    for link, seg, parent in zip(desc.links, rotations, parents, strict=True):
        r = rotation_rpy(link.rpy)
        r = r if parent is None else parent.T @ r
        joint_rotation.append(r if seg is None else r @ seg)
    return ArmModel(
        description=desc, dof=n,
        joint_rotation=np.array(joint_rotation),
        joint_origin=np.array([_vector_in(parent, link.origin)
                               for link, parent in zip(desc.links, parents, strict=True)]),
        axis=np.array([_vector_in(seg, link.axis)
                       for link, seg in zip(desc.links, rotations, strict=True)]),
        base_rotation=rotation_rpy(desc.base_rpy),
        base=np.asarray(desc.base, dtype=np.float64),
        rigid_inertia=np.array(rigid), added_inertia=np.array(added),
        scale_joint=np.array([link.scale_joint - 1 for link in desc.links]),
        weight=weight, mass=mass, centroid=centroid, buoyancy=buoyancy,
        buoyancy_centre=b_centre, gravity=np.asarray(desc.gravity, dtype=np.float64),
        drag_points=tuple(points), drag_weights=tuple(weights),
        drag_unit=np.concatenate(units),
        coulomb=np.array([link.coulomb for link in desc.links]),
        viscous=np.array([link.viscous for link in desc.links]),
        coulomb_velocity=desc.coulomb_velocity,
        tip=np.array([desc.links[-1].length, 0.0, 0.0]),
        link_of_point=link_of_point,
        segment_rotation=np.array([np.eye(3) if seg is None else seg for seg in rotations]),
    )


def paper_description(hydro_model: str = "lumped", configuration_dependent: bool = True,
                      strip_points: int = 5) -> ArmDescription:
    """The paper case (MODEL.md 1, 2, 4) as a description: vertical axes, base on the seabed."""
    def link(name: str, m: float, i: float, r: float, length: float, lc: float, origin: float,
             m_ad: float, i_ad: float, b: float, scale: int) -> Link:
        return Link(name=name, length=length, radius=r, mass=m, centroid=(lc, 0.0, 0.0),
                    inertia=(0.0, i, i), origin=(origin, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
                    added_mass=(m_ad, m_ad, m_ad), added_inertia=(i_ad, i_ad, i_ad),
                    volume=math.pi * r * r * length, drag=b, scale_joint=scale)
    scale = 2 if configuration_dependent else 0
    return ArmDescription(
        name="paper", base=(0.0, 0.0, -5.0), gravity=(0.0, 0.0, -9.8),
        hydro_model=hydro_model, strip_points=strip_points,
        links=(link("link1", 8.0, 0.172, 0.05, 0.5, 0.25, 0.0, 2.0, 0.1, 1.17, 0),
               link("link2", 5.0, 0.067, 0.03, 0.4, 0.2, 0.5, 1.5, 0.04, 0.34, scale)))
