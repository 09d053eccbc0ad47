"""The controller node: one command per /joint_states, from uw_arm_controller.law.

Publishes /arm/effort_commands (tau_k), /controller/estimates (the a^_k used
for tau_k) and /controller/desired_joint_states (qd_k, dqd_k), then updates
a^ by forward Euler (MODEL.md 6).
"""
from __future__ import annotations

import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_controller import law
from uw_arm_sim import convert, topics
from uw_arm_sim.qos import graph_qos, peer_qos
from uw_arm_sim.ros_params import dataclass_names, declare_dataclass, on_valid_change
from uw_arm_sim.runtime import install_sigterm, spin_until
from uw_arm_sim.scenario import RunParams


class ControllerNode(Node):
    """The adaptive-robust law (or the baseline) in the loop."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.params = declare_dataclass(self, law.ControllerParams)
        self.dt = declare_dataclass(self, RunParams, exclude=(
            "steps", "initial_q", "initial_dq")).dt_ns / 1e9
        # Gains and mode may change on the running graph, from the next step on.
        on_valid_change(self, law.ControllerParams, dataclass_names(law.ControllerParams),
                        self.apply_params)

        qos = graph_qos()
        self.pub_effort = self.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS, qos)
        self.pub_estimates = self.create_publisher(Float64MultiArray, topics.ESTIMATES, qos)
        self.pub_desired = self.create_publisher(JointState, topics.DESIRED_JOINT_STATES, qos)
        self.create_subscription(JointState, topics.JOINT_STATES, self.on_joint_states,
                                 peer_qos())

        self.a_hat = np.asarray(self.params.a_hat0, dtype=np.float64)

    def on_joint_states(self, msg: JointState) -> None:
        try:
            q, dq = joint_arrays(msg)
        except ValueError as err:
            self.get_logger().error(f"{topics.JOINT_STATES}: dropped message: {err}")
            return
        t = convert.ns_from_stamp(msg.header.stamp) / 1e9
        tau, a_next = law.step(self.a_hat, t, q, dq, self.dt, self.params)
        qd, dqd, _ = law.desired_trajectory(t)
        self.pub_effort.publish(
            convert.multiarray_from_vector(tau, convert.EFFORT_LABEL, Float64MultiArray))
        self.pub_estimates.publish(
            convert.multiarray_from_vector(self.a_hat, convert.ESTIMATES_LABEL,
                                           Float64MultiArray))
        desired = JointState(name=list(topics.JOINT_NAMES))
        desired.header.stamp = msg.header.stamp
        desired.position, desired.velocity = qd.tolist(), dqd.tolist()
        self.pub_desired.publish(desired)
        self.a_hat = a_next

    def apply_params(self, params: law.ControllerParams) -> None:
        self.params = params
        self.get_logger().info(f"controller parameters now {params}")

    def wait_for_acks(self, timeout: float = 5.0) -> None:
        for pub in (self.pub_effort, self.pub_estimates, self.pub_desired):
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout))


#: Beyond these a joint state is absurd, not a state of this arm (rad, rad/s).
MAX_ANGLE, MAX_SPEED = 1e3, 1e3


def joint_arrays(msg: JointState) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) in the contract's joint order; ValueError naming what is wrong."""
    if tuple(msg.name) != topics.JOINT_NAMES:
        raise ValueError(f"joint names {list(msg.name)}, expected {list(topics.JOINT_NAMES)}")
    q, dq = np.array(msg.position, dtype=np.float64), np.array(msg.velocity, dtype=np.float64)
    if q.shape != (2,) or dq.shape != (2,):
        raise ValueError(f"expected 2 positions and 2 velocities, got {q.size} and {dq.size}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise ValueError("non-finite position or velocity")
    if np.max(np.abs(q)) > MAX_ANGLE or np.max(np.abs(dq)) > MAX_SPEED:
        raise ValueError(f"absurd state: |q| beyond {MAX_ANGLE:g} rad or |dq| beyond "
                         f"{MAX_SPEED:g} rad/s")
    return q, dq


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_sigterm()
    node = None
    try:
        node = ControllerNode()
        spin_until(node)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except ValueError as err:
        print(f"controller: {err}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.wait_for_acks()
            node.destroy_node()
        rclpy.try_shutdown()
