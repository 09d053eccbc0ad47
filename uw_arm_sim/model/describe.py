"""What an arm is, as the plant will run it, and where each value came from.

Pure (numpy, YAML). :func:`arm_table` is the table that ``uwarm describe ARM`` prints
and the plant logs at start: per link its joint and limits, its segment (direction in
the link frame, length), its strip (or lumped) points in the link frame, and each
hydrodynamic value with its source: ``given`` (the arm or hydrodynamics file),
``URDF`` (read or derived from it) or ``default`` (neither gave it); then V_f.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uw_arm_sim.model import arm_files
from uw_arm_sim.model.arm import ArmDescription, Link
from uw_arm_sim.model.sea import OceanParams

#: The per-link values the table shows, after the segment and the points.
HYDRO_FIELDS = ("radius", "added_mass", "added_inertia", "volume", "buoyancy_centre", "drag",
                "drag_point", "coulomb", "viscous", "scale_joint")
#: What a URDF gives a link (the rest of Link is the hydrodynamics file's or a default).
FROM_URDF = ("coulomb", "viscous")


def _raw_links(path: Path, desc: ArmDescription) -> tuple[list[Mapping[str, Any]] | None, str]:
    """Each link's mapping as the file gives it (None for a bare URDF), and the URDF path
    the arm was read from ("" for an arm file)."""
    if path.suffix == ".urdf":
        return None, str(path)
    data = yaml.safe_load(path.read_text())
    if isinstance(data, Mapping) and "urdf" in data:
        links = data.get("links") or {}
        return [links.get(link.name, {}) for link in desc.links], \
            str(path.parent / str(data["urdf"]))
    return list(data.get("links", [])), ""


def _text(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, tuple | list | np.ndarray):
        return "[" + ", ".join(f"{float(v):.4g}" for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _segment_source(link: Link, raw: Mapping[str, Any] | None, urdf: bool,
                    next_joint: str) -> tuple[str, str]:
    """(where the segment's direction, its length came from)."""
    where = f"to joint '{next_joint}'" if next_joint else "to the farthest fixed frame"

    def source(key: str) -> str:
        if raw is not None and key in raw:
            return "given"
        return f"URDF ({where})" if urdf else "default"
    return source("segment"), source("length")


def arm_table(name_or_path: str, ocean: OceanParams | None = None,
              joint_stops: bool = False) -> str:
    """The table of the arm ``arm_description`` names (ValueError as for the nodes);
    ``joint_stops``: the plant's parameter (the arm's own joint_stops counts too)."""
    desc = arm_files.arm_from_parameter(name_or_path)
    path = arm_files.arm_path(name_or_path)
    raw_links, urdf_path = _raw_links(path, desc)
    return description_table(desc, raw_links, str(path), urdf_path, ocean, joint_stops)


def description_table(desc: ArmDescription, raw_links: list[Mapping[str, Any]] | None,
                      path: str, urdf_path: str, ocean: OceanParams | None = None,
                      joint_stops: bool = False) -> str:
    """The table of ``desc``; ``raw_links``: each link's mapping as its file gave it
    (None: a bare URDF, nothing given)."""
    model = arm_files.arm_model(desc)
    urdf = bool(desc.source_urdf)
    source = f"{path}" + (f", URDF {urdf_path}" if urdf_path and urdf_path != path else "")
    points_per_link = [len(p) for p in model.drag_points]
    lines = [f"arm {desc.name!r} ({source}): {desc.dof} joints, {desc.hydro_model} model, "
             f"{model.n_points} hydro points; base {_text(desc.base)} m, "
             f"rpy {_text(desc.base_rpy)} rad; joint stops "
             f"{'on' if desc.joint_stops or joint_stops else 'off'}"]
    rows = [("link", "joint", "value", "", "from")]
    names = desc.joint_names
    for i, link in enumerate(desc.links):
        raw = raw_links[i] if raw_links is not None else None
        given = set(raw) if raw is not None else set()
        joint = names[i]
        kind = "revolute" if link.position_limits is not None else "continuous"
        next_joint = names[i + 1] if i + 1 < desc.dof else ""
        seg_from, len_from = _segment_source(link, raw, urdf, next_joint)
        limits = ", ".join(
            f"{label} {_text(value)}" for label, value in (
                ("position", link.position_limits), ("velocity", link.velocity_limit),
                ("effort", link.effort_limit)))
        limit_from = "URDF" if urdf else ("given" if given & {
            "position_limits", "velocity_limit", "effort_limit"} else "default")
        rows.append((link.name, f"{joint} ({kind})", "limits", limits, limit_from))
        rows.append(("", "", "segment", _text(link.segment), seg_from))
        rows.append(("", "", "length", f"{link.length:.4g} m", len_from))
        start = sum(points_per_link[:i])
        pts = np.asarray(model.segment_rotation[i]) @ np.asarray(model.drag_points[i]).T
        rows.append(("", "", f"{desc.hydro_model} points",
                     " ".join(_text(p) for p in pts.T) + " m (link frame)",
                     f"#{start}..{start + points_per_link[i] - 1}"))
        for key in HYDRO_FIELDS:
            value = getattr(link, key)
            if key in given:
                origin = "given"
            elif urdf and key in FROM_URDF:
                origin = "URDF"
            else:
                origin = "default"
            if value is None and key in ("buoyancy_centre", "drag_point"):
                value = "the centroid"
            rows.append(("", "", key, _text(value), origin))
    widths = [max(len(r[c]) for r in rows) for c in range(5)]
    lines += ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
              for row in rows]
    sea = ocean or OceanParams()
    lines.append(f"V_f {arm_files.speed_bound(desc, sea):.4g} m/s: the largest fluid speed "
                 f"at the arm's hydro points in {'this' if ocean else 'the default'} sea "
                 f"(highest point {arm_files.highest_point(desc):.4g} m; what the controller "
                 f"derives when fluid_speed_bound is 0)")
    return "\n".join(lines)
