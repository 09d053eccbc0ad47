"""``uwarm topics`` and ``uwarm echo``: ``ros2 topic list -t`` and ``ros2 topic echo``.

A hidden node (``_uwarm``, like ros2cli's ``_ros2cli_node``) in a private context
looks at the live graph. Discovery has no end signal, so both wait on conditions
with a deadline: ``topics`` for ``--spin-time`` and then until what discovery finds has
not changed for ``SETTLE_S``, ``echo`` until the topic has a publisher. The echo reader
adapts to the publishers as ros2 does: reliable if all offer reliable, transient
local if all offer it (so it gets a latched topic's message however late it starts;
the per-step topics are volatile), over the ``sensor_data`` profile.
"""

from __future__ import annotations

import copy
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSPresetProfiles, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from uw_arm_sim.graph.runtime import install_sigterm

#: Quiet time after which ``topics`` takes discovery as done.
SETTLE_S = 0.5
#: The least time ``topics`` gives discovery (``--spin-time``; ros2cli's default is 0.5 s,
#: made up for by its daemon). Fast DDS announces each participant every 3 s: a node
#: whose first announcements were missed (a loaded machine: gaps of 2 s were measured
#: between one node's discovery and the next) is seen within one period.
SPIN_TIME_S = 3.5
#: The profile ros2 topic echo starts from before adapting to the publishers.
BASE_PROFILE = "sensor_data"
_POLL_S = 0.02


def check_seconds(name: str, value: float | None, allow_zero: bool = False) -> None:
    """ValueError naming ``name`` unless ``value`` is None or a finite number > 0 (>= 0)."""
    if value is None:
        return
    ok = 0.0 <= value < float("inf") if allow_zero else 0.0 < value < float("inf")
    if not ok:
        raise ValueError(f"{name} must be a number {'>=' if allow_zero else '>'} 0 s, "
                         f"got {value!r}")


@contextmanager
def graph_node(ros_args: list[str] | None = None) -> Iterator[Node]:
    """A hidden node in a private context, shut down on leaving."""
    context = rclpy.Context()
    rclpy.init(
        args=["uwarm", "--ros-args", *(ros_args or [])],
        context=context,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    install_sigterm()
    node = Node(
        "_uwarm", context=context, enable_rosout=False, start_parameter_services=False
    )
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def full_topic_name(name: str) -> str:
    """``name`` made absolute (as ros2 does, relative to /); ValueError if invalid."""
    try:
        return expand_topic_name(name, "uwarm", "/")
    except ValueError:
        raise ValueError(f"invalid topic name {name!r}") from None


def graph_snapshot(node: Node) -> tuple:
    """What discovery has found so far: nodes, topics with types, endpoints per topic."""
    names = sorted(node.get_node_names_and_namespaces())
    found = sorted((name, tuple(types)) for name, types in node.get_topic_names_and_types())
    counts = tuple((name, node.count_publishers(name), node.count_subscribers(name))
                   for name, _ in found)
    return tuple(names), tuple(found), counts


def discover_topics(
    node: Node, wait_s: float, include_hidden: bool = False, spin_time_s: float = SPIN_TIME_S
) -> list[tuple[str, list[str]]]:
    """(name, types) of the graph's topics, sorted, once discovery has settled.

    Discovery has no end signal: this waits ``spin_time_s`` at least (as ros2cli's
    ``--spin-time``), then until nothing discovery finds (nodes, topics, types, the
    endpoints of each topic) has changed for SETTLE_S; at ``wait_s`` at the latest.
    """
    check_seconds("--wait", wait_s)
    check_seconds("--spin-time", spin_time_s, allow_zero=True)
    start = time.monotonic()
    deadline = start + max(wait_s, spin_time_s)
    seen = graph_snapshot(node)
    changed = start
    while True:
        now = time.monotonic()
        current = graph_snapshot(node)
        if current != seen:
            seen, changed = current, now
        settled = now - start >= spin_time_s and now - changed >= SETTLE_S
        if settled or now >= deadline:
            break
        time.sleep(_POLL_S)
    return sorted(
        (name, list(types))
        for name, types in seen[1]
        if include_hidden or not topic_or_service_is_hidden(name)
    )


def format_topics(rows: list[tuple[str, list[str]]], show_types: bool = True) -> str:
    """``ros2 topic list`` lines: ``/name [type]`` (``-t``) or ``/name``."""
    if show_types:
        return "\n".join(f"{name} [{', '.join(types)}]" for name, types in rows)
    return "\n".join(name for name, _ in rows)


def wait_for_type(node: Node, topic: str, wait_s: float) -> tuple[str, list[TopicEndpointInfo]]:
    """The type of ``topic`` and its publishers, waiting up to wait_s for a publisher.

    A topic known only from subscribers gives its type and no publishers at the
    deadline; an unknown topic is a TimeoutError.
    """
    check_seconds("--wait", wait_s)
    deadline = time.monotonic() + wait_s
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic)
        publishers = node.get_publishers_info_by_topic(topic)
        if (types and publishers) or time.monotonic() >= deadline:
            break
        time.sleep(_POLL_S)
    if not types:
        raise TimeoutError(f"topic {topic} not found on the graph within {wait_s} s")
    if len(types) > 1:
        raise ValueError(f"topic {topic} has more than one type: {', '.join(types)}")
    return types[0], publishers


def choose_qos(
    publishers: list[TopicEndpointInfo],
    reliability: str | None = None,
    durability: str | None = None,
    depth: int | None = None,
) -> QoSProfile:
    """The reader QoS of ros2 topic echo: explicit settings, else adapted to the publishers."""
    # A copy: rclpy hands out the preset object itself.
    profile = copy.copy(QoSPresetProfiles.get_from_short_key(BASE_PROFILE))
    if reliability or durability or depth is not None:
        if reliability:
            profile.reliability = ReliabilityPolicy.get_from_short_key(reliability)
        if durability:
            profile.durability = DurabilityPolicy.get_from_short_key(durability)
        if depth is not None:
            profile.depth = depth
        return profile
    if not publishers:
        return profile
    offered = [p.qos_profile for p in publishers]
    all_reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    all_transient = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    profile.reliability = (
        ReliabilityPolicy.RELIABLE if all_reliable else ReliabilityPolicy.BEST_EFFORT
    )
    profile.durability = (
        DurabilityPolicy.TRANSIENT_LOCAL if all_transient else DurabilityPolicy.VOLATILE
    )
    return profile


def echo(
    node: Node,
    topic: str,
    msg_cls: type,
    qos: QoSProfile,
    write: Callable[[Any], None],
    once: bool = False,
    timeout_s: float | None = None,
    count: int | None = None,
) -> int:
    """Pass each message of ``topic`` to ``write``; the number passed.

    Ends after the first with ``once``, after ``count`` messages, after timeout_s
    seconds if given, or on Ctrl-C / shutdown.
    """
    check_seconds("--timeout", timeout_s)
    if count is not None and count < 1:
        raise ValueError(f"--count must be an integer >= 1, got {count}")
    limit = 1 if once else count
    passed = 0

    def on_message(msg: Any) -> None:
        nonlocal passed
        if limit is not None and passed >= limit:
            return
        write(msg)
        passed += 1

    node.create_subscription(msg_cls, topic, on_message, qos)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while node.context.ok() and not (limit is not None and passed >= limit):
            if deadline is not None and time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()
    return passed


def quiet_broken_pipe() -> None:
    """After a reader of stdout went away (``| head``): no second error at exit."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
