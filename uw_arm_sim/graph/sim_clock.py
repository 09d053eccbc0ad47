"""A node's sim time from the step stamps it already takes, with use_sim_time kept.

rclpy's TimeSource answers ``use_sim_time: true`` with a /clock subscription of its
own: one more delivery and one more Python callback per node per step (on this
machine about a tenth of the graph's CPU). Every node of this graph reads the step's
stamp anyway: the plant writes it, the ocean and the recorder read /clock, the
controller /joint_states (stamped as the step's /clock). :class:`StepClock` sets the
node's ROS time from that stamp and drops the TimeSource's subscription.

``use_sim_time`` keeps its meaning: false gives the node wall time (the stamps set here
are then ignored by rclpy), true gives it the step's time, at start or set at run time.
Where rclpy's internals differ from those of Jazzy's rclpy (7.x), the TimeSource keeps
its subscription: the same times, at its cost.
"""
from __future__ import annotations

from typing import Any

from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time

USE_SIM_TIME = "use_sim_time"


class StepClock:
    """Sets ``node``'s ROS time (``set(ns)``) from the stamps of its steps."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.clock = node.get_clock()
        self.time_source: Any = getattr(node, "_time_source", None)
        self.drop_clock_subscription()
        # The TimeSource subscribes again when use_sim_time is set true at run time.
        node.add_post_set_parameters_callback(self.on_parameters_set)

    def drop_clock_subscription(self) -> None:
        sub = getattr(self.time_source, "_clock_sub", None)
        if sub is not None and hasattr(self.time_source, "_last_time_set"):
            self.node.destroy_subscription(sub)
            self.time_source._clock_sub = None

    def on_parameters_set(self, params: list[Parameter]) -> None:
        if any(p.name == USE_SIM_TIME for p in params):
            self.drop_clock_subscription()

    def set(self, ns: int) -> None:
        """The node's ROS time is now the step's stamp, ``ns`` (ns)."""
        now = Time(nanoseconds=ns, clock_type=ClockType.ROS_TIME)
        self.clock.set_ros_time_override(now)
        if self.time_source is not None:
            self.time_source._last_time_set = now  # what a clock attached later starts at
