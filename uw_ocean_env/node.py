"""The ocean node: the water's velocity where the plant asks, at the plant's time.

It pairs the k-th /clock with the k-th /plant/hydro_points (both carry one
message per step, in order) and answers with /ocean/current and
/ocean/wave_velocity at those points (uw_ocean_env.ocean).
"""
from __future__ import annotations

import sys
from collections import deque

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from uw_arm_sim import convert, topics
from uw_arm_sim.qos import graph_qos
from uw_arm_sim.ros_params import dataclass_names, declare_dataclass, on_valid_change
from uw_arm_sim.runtime import install_sigterm, spin_until
from uw_ocean_env import ocean

#: Beyond this a hydro point is absurd, not a point of the arm (m).
MAX_DISTANCE = 1e4


class OceanNode(Node):
    """Waves and current (MODEL.md 3) answering the plant step by step."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ocean", **kwargs)
        self.params = declare_dataclass(self, ocean.OceanParams)
        ocean.check_unbroken(self.params)
        # The current and the waves may change on the running graph, from the next step on.
        on_valid_change(self, ocean.OceanParams, dataclass_names(ocean.OceanParams),
                        self.apply_params, ocean.check_unbroken)

        qos = graph_qos()
        self.pub_current = self.create_publisher(Float64MultiArray, topics.OCEAN_CURRENT, qos)
        self.pub_wave = self.create_publisher(
            Float64MultiArray, topics.OCEAN_WAVE_VELOCITY, qos)
        self.create_subscription(Clock, topics.CLOCK, self.on_clock, qos)
        self.create_subscription(Float64MultiArray, topics.HYDRO_POINTS, self.on_points, qos)

        self.times: deque[float] = deque()
        self.points: deque[np.ndarray] = deque()

    def on_clock(self, msg: Clock) -> None:
        self.times.append(convert.ns_from_stamp(msg.clock) / 1e9)
        self.answer()

    def on_points(self, msg: Float64MultiArray) -> None:
        try:
            points = convert.points_from_multiarray(msg)
            if not np.all(np.isfinite(points)):
                raise ValueError("non-finite point")
            if np.max(np.abs(points), initial=0.0) > MAX_DISTANCE:
                raise ValueError(f"absurd point: beyond {MAX_DISTANCE:g} m from the origin")
        except ValueError as err:
            self.get_logger().error(f"{topics.HYDRO_POINTS}: dropped message: {err}")
            return
        self.points.append(points)
        self.answer()

    def apply_params(self, params: ocean.OceanParams) -> None:
        self.params = params
        self.get_logger().info(f"ocean parameters now {params}")

    def answer(self) -> None:
        while self.times and self.points:
            t, points = self.times.popleft(), self.points.popleft()
            self.pub_current.publish(convert.multiarray_from_points(
                ocean.current_velocity(points, t, self.params), Float64MultiArray))
            self.pub_wave.publish(convert.multiarray_from_points(
                ocean.wave_velocity(points, t, self.params), Float64MultiArray))

    def wait_for_acks(self, timeout: float = 5.0) -> None:
        for pub in (self.pub_current, self.pub_wave):
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout))


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_sigterm()
    node = None
    try:
        node = OceanNode()
        spin_until(node)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ValueError as err:
        print(f"ocean: {err}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.wait_for_acks()
            node.destroy_node()
        rclpy.try_shutdown()
