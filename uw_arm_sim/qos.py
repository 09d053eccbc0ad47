"""The QoS of every graph topic (msg_defs/CONTRACT.md)."""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)

from uw_arm_sim import topics


def graph_qos() -> QoSProfile:
    """Reliable, transient-local, keep-last topics.QOS_DEPTH."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=topics.QOS_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def peer_qos() -> QoSProfile:
    """What the controller reads /joint_states with: reliable, volatile, same depth.

    Volatile, so that a controller started in place of a dead one answers the
    plant's next step, not the whole history (the plant's start waits for it to
    match, so the first step is never missed).
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=topics.QOS_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def latched_qos() -> QoSProfile:
    """One message per run (topics.LATCHED_TOPICS): reliable, transient-local, depth 1.

    As robot_state_publisher offers /robot_description: a reader that matches at any
    time, before or after the message was published, gets it.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def qos_for(topic: str) -> QoSProfile:
    """The QoS a reader of ``topic`` needs: the graph's, the latched one, or rclpy's for
    parameter events."""
    if topic == topics.PARAMETER_EVENTS:
        return qos_profile_parameter_events
    if topic in topics.LATCHED_TOPICS:
        return latched_qos()
    return graph_qos()
