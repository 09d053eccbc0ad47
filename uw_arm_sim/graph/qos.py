"""The QoS of every graph topic (msg_defs/CONTRACT.md).

Per-step topics are reliable and **volatile**, publishers and readers alike: a reader
built from rclpy's or ros2cli's defaults (reliable or best effort, volatile or transient
local) matches a graph publisher, and a graph reader matches a publisher built from
rclpy's defaults (reliable, volatile or transient local). A late reader (``ros2 topic
echo``) gets the messages from the moment it matched, never a history. What a reader
needs from step 0 on it gets because every node waits, before it takes its first input,
until each of its publishers has matched the readers it must serve
(:func:`readers_needed`, :func:`matched`).
"""
from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)

from uw_arm_sim.graph import qos_policy, topics
from uw_arm_sim.graph.qos_policy import QosPolicy

#: Topics that only a recorder reads in the graph (no peer answers them).
RECORDED_ONLY = (topics.ACTUAL_PARAMETERS, topics.ESTIMATES, topics.DESIRED_JOINT_STATES)


def profile(policy: QosPolicy) -> QoSProfile:
    """The rclpy profile of ``policy`` (qos_policy): keep last, reliable or best effort,
    volatile or transient local."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=policy.depth,
        reliability=ReliabilityPolicy.RELIABLE if policy.reliable
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if policy.transient_local
        else DurabilityPolicy.VOLATILE,
    )


def graph_qos() -> QoSProfile:
    """Reliable, volatile, keep-last topics.QOS_DEPTH (qos_policy.GRAPH).

    The depth is a slow reader's margin (a reliable keep-last writer drops its oldest
    unacknowledged sample when full), not a history: a volatile writer forgets a sample
    once every reader has acknowledged it, and a reader that matches late gets nothing
    older than its match.
    """
    return profile(qos_policy.GRAPH)


def peer_qos() -> QoSProfile:
    """What the controller reads /joint_states with: reliable, volatile, depth 1
    (qos_policy.PEER).

    In lockstep one state at most is ever unanswered; in real time a late controller
    answers the newest state, not a queue of old ones. A controller started in place of
    a dead one hears the plant's next state (the plant steps on under its safe action).
    """
    return profile(qos_policy.PEER)


def latched_qos() -> QoSProfile:
    """One message per run (topics.LATCHED_TOPICS): reliable, transient-local, depth 1
    (qos_policy.LATCHED).

    As robot_state_publisher offers /robot_description: a reader that matches at any
    time, before or after the message was published, gets it.
    """
    return profile(qos_policy.LATCHED)


def qos_for(topic: str) -> QoSProfile:
    """The QoS a reader of ``topic`` needs: the graph's, the latched one, or rclpy's for
    parameter events."""
    if topic == topics.PARAMETER_EVENTS:
        return qos_profile_parameter_events
    return profile(qos_policy.offered(topic))


def readers_needed(topic: str, min_subscriptions: int) -> int:
    """The readers a graph publisher of ``topic`` must have matched before its first
    message: ``min_subscriptions`` (1: the graph's peers alone, 2: and a recorder) for a
    topic a peer answers, one fewer for a topic only a recorder reads."""
    return max(0, min_subscriptions - 1) if topic in RECORDED_ONLY else min_subscriptions


def _serves(writer: QoSProfile, reader: QoSProfile) -> bool:
    """DDS's request-offered rule for reliability and durability."""
    reliable_ok = not (reader.reliability == ReliabilityPolicy.RELIABLE
                       and writer.reliability != ReliabilityPolicy.RELIABLE)
    durable_ok = not (reader.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      and writer.durability != DurabilityPolicy.TRANSIENT_LOCAL)
    return reliable_ok and durable_ok


def matched(node: Node, publisher, needed: int) -> bool:
    """``publisher`` has matched ``needed`` readers, and every reader of its topic the
    node has discovered that it can serve (a recorder started before the graph)."""
    topic = publisher.topic_name
    offered = publisher.qos_profile
    known = sum(1 for info in node.get_subscriptions_info_by_topic(topic)
                if _serves(offered, info.qos_profile))
    return publisher.get_subscription_count() >= max(needed, known)
