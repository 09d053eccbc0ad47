"""The plant node: owns simulated time, integrates the arm in lockstep with its peers.

Per step k it publishes /clock, /joint_states, /plant/hydro_points and
/plant/actual_parameters, waits for /arm/effort_commands and both ocean
topics of step k, takes one RK4 step (uw_arm_sim.plant.step) and goes on.
"""
from __future__ import annotations

import sys

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim import convert, plant, topics
from uw_arm_sim.qos import graph_qos
from uw_arm_sim.ros_params import declare_dataclass
from uw_arm_sim.runtime import install_sigterm, spin_until
from uw_arm_sim.scenario import RunParams

INPUTS = (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY)


class PlantNode(Node):
    """The undersea arm (MODEL.md 4), stepped once per lockstep round."""

    def __init__(self, **kwargs) -> None:
        super().__init__("plant", **kwargs)
        self.arm = declare_dataclass(self, plant.ArmParams)
        self.run = declare_dataclass(self, RunParams)
        # Readers each of /joint_states and /plant/hydro_points must have before
        # step 0: 1 for the peers alone, 2 with a recorder.
        self.min_subscriptions = self.declare_parameter("min_subscriptions", 1).value
        self.ack_timeout = self.declare_parameter("ack_timeout", 5.0).value

        qos = graph_qos()
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, qos)
        self.pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, qos)
        self.pub_points = self.create_publisher(Float64MultiArray, topics.HYDRO_POINTS, qos)
        self.pub_actual = self.create_publisher(
            Float64MultiArray, topics.ACTUAL_PARAMETERS, qos)
        self.subs = [
            self.create_subscription(
                Float64MultiArray, topic, lambda msg, topic=topic: self.on_input(topic, msg),
                qos)
            for topic in INPUTS
        ]
        # Wall time: sim time stands still until the plant's first /clock.
        self.start_timer = self.create_timer(
            0.01, self.try_start, clock=RosClock(clock_type=ClockType.STEADY_TIME))

        self.k = 0
        self.x = np.concatenate((self.run.initial_q, self.run.initial_dq)).astype(np.float64)
        self.effort = np.zeros(2)
        self.points = np.zeros((2, 3))
        self.inputs: dict[str, np.ndarray] = {}
        self.done = False

    def try_start(self) -> None:
        """Publish step 0 once the peers (and a recorder, if asked for) have matched."""
        outputs = (self.pub_joints, self.pub_points)
        if min(p.get_subscription_count() for p in outputs) < self.min_subscriptions:
            return
        if min(s.get_publisher_count() for s in self.subs) < 1:
            return
        self.start_timer.cancel()
        self.get_logger().info(
            f"peers matched; running {self.run.steps} steps of {self.run.dt} s")
        self.publish_step()

    def on_input(self, topic: str, msg: Float64MultiArray) -> None:
        try:
            if topic == topics.EFFORT_COMMANDS:
                value = convert.vector_from_multiarray(msg, expected_len=2)
            else:
                value = convert.points_from_multiarray(msg)
                if value.shape != self.points.shape:
                    raise ValueError(f"expected {self.points.shape[0]} points")
            if not np.all(np.isfinite(value)):
                raise ValueError("non-finite values")
        except ValueError as err:
            self.get_logger().error(f"{topic}: dropped message: {err}")
            return
        if topic in self.inputs:
            self.get_logger().error(f"{topic}: dropped a second message for step {self.k}")
            return
        self.inputs[topic] = value
        if len(self.inputs) == len(INPUTS):
            self.advance()

    def advance(self) -> None:
        tau = self.inputs[topics.EFFORT_COMMANDS]
        u_fluid = self.inputs[topics.OCEAN_CURRENT] + self.inputs[topics.OCEAN_WAVE_VELOCITY]
        self.inputs.clear()
        if self.k >= self.run.steps:
            self.done = True
            return
        self.x = plant.step(self.x, tau, u_fluid, self.run.dt_ns / 1e9, self.arm)
        self.effort = tau
        self.k += 1
        self.publish_step()

    def publish_step(self) -> None:
        stamp = convert.stamp_from_ns(self.k * self.run.dt_ns, Time)
        q, dq = self.x[:2], self.x[2:]
        self.points = plant.hydro_points(q, self.arm)
        self.pub_clock.publish(Clock(clock=stamp))
        joints = JointState(name=list(topics.JOINT_NAMES))
        joints.header.stamp = stamp
        joints.position, joints.velocity, joints.effort = q.tolist(), dq.tolist(), \
            self.effort.tolist()
        self.pub_joints.publish(joints)
        self.pub_points.publish(convert.multiarray_from_points(self.points, Float64MultiArray))
        self.pub_actual.publish(convert.multiarray_from_vector(
            plant.actual_parameters(q, self.arm), convert.ESTIMATES_LABEL, Float64MultiArray))

    def wait_for_acks(self) -> None:
        """Hold the last messages until every reader has them (reliable QoS)."""
        for pub in (self.pub_clock, self.pub_joints, self.pub_points, self.pub_actual):
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=self.ack_timeout))


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_sigterm()
    node = None
    try:
        node = PlantNode()
        spin_until(node, lambda: node.done)
        node.get_logger().info(f"finished at step {node.k}")
        return 0 if node.done else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0 if node is not None and node.done else 130
    except ValueError as err:
        print(f"plant: {err}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.wait_for_acks()
            node.destroy_node()
        rclpy.try_shutdown()
