"""The graph meets the QoS of rclpy's and ros2cli's defaults (msg_defs/CONTRACT.md, QoS).

Publishers and subscribers built from rclpy's default profiles (``QoSProfile(depth=10)``,
what ``ros2 topic pub`` offers; ``qos_profile_system_default``, what ros2_control's
forward-command publishers offer; a transient-local publisher; ``qos_profile_sensor_data``,
the best-effort base of ``ros2 topic echo``) talk to the nodes, and a reader that matches
a running graph gets the current messages: no history, no "message lost".
"""
from __future__ import annotations

import time

import numpy as np
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    qos_profile_sensor_data,
    qos_profile_system_default,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.plant.node import PlantNode

ROS2_TOPIC_PUB = QoSProfile(depth=10)  # ros2cli's 'default': reliable, volatile
LATCHING = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
POINTS = [[0.25, 0.0, -5.0], [0.7, 0.0, -5.0]]


def spin_until(executor, condition, deadline_s=10.0, tick=None):
    deadline = time.monotonic() + deadline_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met before the deadline"
        wait = tick() if tick is not None else 0.02
        executor.spin_once(timeout_sec=min(wait, 0.02))


def joints(k: int) -> JointState:
    msg = JointState(name=list(topics.JOINT_NAMES), position=[0.1, 0.2], velocity=[0.0, 0.0])
    msg.header.stamp = convert.stamp_from_ns(k * 1_000_000, type(msg.header.stamp))
    return msg


def test_the_controller_answers_default_profile_tools(context):
    controller = ControllerNode(context=context)
    tool = Node("tool", context=context)
    got: dict[str, list] = {topics.EFFORT_COMMANDS: [], topics.ESTIMATES: [],
                            topics.DESIRED_JOINT_STATES: []}
    tool.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS,
                             got[topics.EFFORT_COMMANDS].append, qos_profile_system_default)
    tool.create_subscription(Float64MultiArray, topics.ESTIMATES,
                             got[topics.ESTIMATES].append, qos_profile_sensor_data)
    tool.create_subscription(JointState, topics.DESIRED_JOINT_STATES,
                             got[topics.DESIRED_JOINT_STATES].append, ROS2_TOPIC_PUB)
    pub = tool.create_publisher(JointState, topics.JOINT_STATES, ROS2_TOPIC_PUB)
    executor = SingleThreadedExecutor(context=context)
    for node in (controller, tool):
        executor.add_node(node)
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 1)
        pub.publish(joints(0))
        spin_until(executor, lambda: all(len(v) == 1 for v in got.values()))
    finally:
        executor.shutdown()
        controller.destroy_node()
        tool.destroy_node()
    assert np.all(np.isfinite(got[topics.EFFORT_COMMANDS][0].data))


def test_the_plant_hears_ros2_topic_pub_and_forward_command_publishers(context):
    # Re-simulation's queue mode: the k-th message of each input is step k's.
    plant = PlantNode(context=context, parameter_overrides=[
        Parameter("steps", value=3), Parameter("input_mode", value="queue")])
    tool = Node("tool", context=context)
    states: list[JointState] = []
    tool.create_subscription(JointState, topics.JOINT_STATES, states.append,
                             qos_profile_sensor_data)
    tool.create_subscription(Float64MultiArray, topics.HYDRO_POINTS, lambda _: None,
                             ROS2_TOPIC_PUB)
    effort = tool.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS, ROS2_TOPIC_PUB)
    current = tool.create_publisher(Float64MultiArray, topics.OCEAN_CURRENT, LATCHING)
    wave = tool.create_publisher(Float64MultiArray, topics.OCEAN_WAVE_VELOCITY,
                                 qos_profile_system_default)
    executor = SingleThreadedExecutor(context=context)
    for node in (plant, tool):
        executor.add_node(node)
    try:
        spin_until(executor, lambda: plant.started and len(states) == 1, tick=plant.tick)
        for _ in range(3):
            # What `ros2 topic pub ... "{data: [1.0, 0.0]}"` sends: no layout.
            effort.publish(Float64MultiArray(data=[1.0, 0.0]))
            current.publish(convert.multiarray_from_points(np.zeros((2, 3)), Float64MultiArray))
            wave.publish(convert.multiarray_from_points(np.zeros((2, 3)), Float64MultiArray))
        spin_until(executor, lambda: len(states) == 4, tick=plant.tick)
    finally:
        executor.shutdown()
        plant.destroy_node()
        tool.destroy_node()
    assert [list(m.effort) for m in states[1:]] == [[1.0, 0.0]] * 3  # each command applied
    assert states[-1].position[0] > 0.0


def test_a_late_default_reader_gets_current_messages_and_loses_none(context):
    controller = ControllerNode(context=context)
    tool = Node("tool", context=context)
    pub = tool.create_publisher(JointState, topics.JOINT_STATES, ROS2_TOPIC_PUB)
    commands: list = []
    tool.create_subscription(Float64MultiArray, topics.EFFORT_COMMANDS, commands.append,
                             ROS2_TOPIC_PUB)
    late = Node("late", context=context)
    executor = SingleThreadedExecutor(context=context)
    for node in (controller, tool, late):
        executor.add_node(node)
    desired, lost = [], []
    try:
        spin_until(executor, lambda: pub.get_subscription_count() >= 1)
        for k in range(200):  # the run so far, before the late reader exists
            pub.publish(joints(k))
            spin_until(executor, lambda k=k: len(commands) == k + 1)
        # ros2 topic echo's reader on reliable, volatile publishers: sensor_data's depth
        # 5, reliable, volatile; with the event ros2 topic echo warns "message lost" on.
        echo_qos = QoSProfile(depth=5, reliability=qos_profile_system_default.reliability,
                              durability=DurabilityPolicy.VOLATILE)
        late.create_subscription(
            JointState, topics.DESIRED_JOINT_STATES, desired.append, echo_qos,
            event_callbacks=SubscriptionEventCallbacks(message_lost=lost.append))
        writer = next(p for p in controller.publishers
                      if p.topic_name == topics.DESIRED_JOINT_STATES)
        spin_until(executor, lambda: writer.get_subscription_count() >= 1)
        pub.publish(joints(1000))
        spin_until(executor, lambda: len(desired) >= 1)
        for _ in range(20):  # anything else that might still come
            executor.spin_once(timeout_sec=0.01)
    finally:
        executor.shutdown()
        for node in (controller, tool, late):
            node.destroy_node()
    # The current message only: none of the 200 before, nothing lost.
    assert [convert.ns_from_stamp(m.header.stamp) for m in desired] == [1000 * 1_000_000]
    assert lost == []
