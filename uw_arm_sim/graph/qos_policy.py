"""The QoS of the graph's topics as plain values, ROS-free (msg_defs/CONTRACT.md).

Written once here: ``qos`` builds the nodes' rclpy profiles from these, ``bagio`` the
offered QoS a bag's metadata records. Every profile keeps the last ``depth`` samples and
is reliable; the per-step topics are volatile, the latched ones transient local.
"""
from __future__ import annotations

from dataclasses import dataclass

from uw_arm_sim.graph import topics


@dataclass(frozen=True)
class QosPolicy:
    """Keep last ``depth``, reliable or best effort, volatile or transient local."""

    depth: int
    reliable: bool = True
    transient_local: bool = False


#: The per-step topics, publishers and readers alike: the depth is a slow reader's
#: margin, not a history (qos.graph_qos).
GRAPH = QosPolicy(depth=topics.QOS_DEPTH)
#: The controller's /joint_states reader: one state at most is ever unanswered.
PEER = QosPolicy(depth=1)
#: One message per run (topics.LATCHED_TOPICS), for a reader that matches at any time.
LATCHED = QosPolicy(depth=1, transient_local=True)


def offered(topic: str) -> QosPolicy:
    """What the graph offers on ``topic``: LATCHED for the latched topics, else GRAPH."""
    return LATCHED if topic in topics.LATCHED_TOPICS else GRAPH
