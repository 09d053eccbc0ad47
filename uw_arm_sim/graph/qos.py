"""The QoS of every graph topic (msg_defs/CONTRACT.md)."""
from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)

from uw_arm_sim.graph import topics


def graph_qos() -> QoSProfile:
    """Reliable, transient-local, keep-last topics.QOS_DEPTH."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=topics.QOS_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def peer_qos() -> QoSProfile:
    """What the controller reads /joint_states with: reliable, transient local, depth 1.

    Depth 1, so that a controller started in place of a dead one gets the plant's
    latest state at once and answers it, not the history. A volatile reader on the
    plant's deep transient-local writer was first sent the writer's whole history
    (up to QOS_DEPTH samples) and heard nothing new until it had caught up: about
    20 s after 1,700 steps, measured. In lockstep one state at most is ever unanswered.
    """
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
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
