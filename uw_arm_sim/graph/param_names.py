"""A parameters file's keys against what a node declares: the refusal of any other one.

ROS-free, so that ``./run.sh``'s preflight (uw_arm_sim.experiment.preflight) refuses a
misspelled setting before any node starts with the words a node uses when it refuses
it at start (uw_arm_sim.graph.params.refuse_undeclared).

A key in a node's own section that the node does not declare is refused: one line,
naming the key and the closest declared name. A key of a wildcard section (``/**``)
is shared by every node: a node that does not declare it only warns (not for
:data:`SHARED`, the graph-wide names that some nodes leave to others).
"""
from __future__ import annotations

import difflib
import fnmatch
from collections.abc import Iterable, Mapping
from typing import Any

#: what rclpy declares on every node
ROS_DECLARED = ("use_sim_time", "start_type_description_service")
#: /** keys of the graph's scenarios that only some nodes declare (the arm: not the ocean's)
SHARED = ("arm_description",)


def unknown_message(unknown: Iterable[str], known: Iterable[str]) -> str:
    """``unknown parameter 'Kd' (did you mean 'K_D'?)``: one line for all of them; the
    declared names listed when one has no close match."""
    known = sorted(set(known) - set(ROS_DECLARED))
    lowered = {k.lower(): k for k in known}
    parts = []
    for key in sorted(unknown):
        close = difflib.get_close_matches(key.lower(), list(lowered), n=1, cutoff=0.6)
        parts.append(f"'{key}'" + (f" (did you mean '{lowered[close[0]]}'?)" if close else ""))
    word = "parameter" if len(parts) == 1 else "parameters"
    hint = "" if all("did you mean" in p for p in parts) else f"; known: {', '.join(known)}"
    return f"unknown {word} {', '.join(parts)}{hint}"


def is_wildcard(section: str) -> bool:
    return any(c in section for c in "*?")


def matches(section: str, node: str) -> bool:
    """Whether a parameters file's section applies to ``node``: its fully qualified name,
    or a name of the root namespace."""
    fqn = node if node.startswith("/") else f"/{node}"
    name = section if section.startswith("/") else f"/{section}"
    if not is_wildcard(name):
        return name == fqn
    # rcl: ** any run of namespace levels, * one name
    pattern = name.replace("/**", "/*")
    return fnmatch.fnmatchcase(fqn, pattern)


def in_namespace(data: Any, namespace: str,
                 overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """A parameters file's mapping for a graph under ``namespace`` ('' or '/': the root):
    each node's own section (``plant``, ``/plant``) named by the node's full name there
    (``/left/plant``), as rcl applies a section to that name alone; wildcard sections as
    they are. ``overrides``: node -> values set in its own section, in place of ``-p``
    (which names no namespace and, given without a node, may lose to the file's own
    section)."""
    prefix = "/" + namespace.strip("/") if namespace.strip("/") else ""
    out: dict[str, Any] = {}
    for section, body in (data if isinstance(data, Mapping) else {}).items():
        key = str(section)
        out[key if is_wildcard(key) else f"{prefix}/{key.lstrip('/')}"] = body
    for node, values in (overrides or {}).items():
        body = dict(out.get(f"{prefix}/{node}") or {})
        body["ros__parameters"] = {**(body.get("ros__parameters") or {}), **values}
        out[f"{prefix}/{node}"] = body
    return out


def section_keys(data: Any, node: str) -> tuple[set[str], set[str]]:
    """(keys of the sections named for ``node``, keys of the wildcard sections matching
    it) of a parameters file's mapping."""
    own: set[str] = set()
    shared: set[str] = set()
    if not isinstance(data, Mapping):
        return own, shared
    for section, body in data.items():
        params = body.get("ros__parameters") if isinstance(body, Mapping) else None
        if not isinstance(params, Mapping) or not matches(str(section), node):
            continue
        (shared if is_wildcard(str(section)) else own).update(str(k) for k in params)
    return own, shared
