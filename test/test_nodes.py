"""The three nodes in one process equal the one-process reference (MODEL.md 6)."""
from __future__ import annotations

import time

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_kernels import NO_PYTHON_FMA, needs_jit

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import graph_qos
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.config import RunParams
from uw_arm_sim.plant.node import PlantNode
from uw_ocean_env.node import OceanNode

pytestmark = needs_jit(f"the paper plant steps one arm by paper_kernels.step: {NO_PYTHON_FMA}")

STEPS = 60


def spin_until(executor, plant, condition, deadline_s):
    """Spin as the plant's main() does (tick between callbacks) until condition()."""
    deadline = time.monotonic() + deadline_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met before the deadline"
        wait = plant.tick() if not plant.done else 0.05
        executor.spin_once(timeout_sec=min(wait, 0.05))


@pytest.mark.parametrize("mode", ["adaptive_robust", "baseline"])
def test_graph_in_one_process_equals_reference(context, monkeypatch, mode):
    """Bit for bit, with the reference stepping the arm by the plant's compiled step: numpy's
    step (the reference's) rounds its 2x2 solve as the LAPACK it loads does, and
    test_paper_one_arm holds the two steps to that rounding."""
    steps = Parameter("steps", value=STEPS)
    plant = PlantNode(context=context, parameter_overrides=[steps])
    ocean = OceanNode(context=context)
    controller = ControllerNode(
        context=context, parameter_overrides=[Parameter("mode", value=mode)])
    probe = Node("probe", context=context)
    seen: dict[str, list] = {topics.JOINT_STATES: [], topics.ESTIMATES: []}
    probe.create_subscription(JointState, topics.JOINT_STATES,
                              seen[topics.JOINT_STATES].append, graph_qos())
    probe.create_subscription(Float64MultiArray, topics.ESTIMATES,
                              seen[topics.ESTIMATES].append, graph_qos())
    executor = SingleThreadedExecutor(context=context)
    nodes = (plant, ocean, controller, probe)
    for node in nodes:
        executor.add_node(node)
    try:
        spin_until(executor, plant,
                   lambda: plant.done and len(seen[topics.ESTIMATES]) == STEPS + 1, 20.0)
    finally:
        # Destroyed now, not whenever they are collected: a node left alive keeps its
        # name's /rosout publisher (rcl registers one per logger name) and its latched
        # topics' messages, and a later test on the same domain would see them.
        executor.shutdown()
        for node in nodes:
            node.destroy_node()

    monkeypatch.setattr(paper_arm, "step",
                        lambda x, tau, u, dt, arm: plant.model.step(x, tau, u, dt))
    ref = simulate(Scenario(run=RunParams(steps=STEPS), controller=controller.params))
    joints = seen[topics.JOINT_STATES]
    assert len(joints) == STEPS + 1
    # Bits held equal on any machine: in this one process the nodes and the reference call
    # the same functions (the plant's compiled step, the ocean's and the law's numpy code for
    # one arm) on the same float64 inputs in the same order, and the messages carry float64
    # unchanged; nothing on either side is a different BLAS/LAPACK or libm path.
    assert_array_equal(np.array([m.position for m in joints]), ref["q"])
    assert_array_equal(np.array([m.velocity for m in joints]), ref["dq"])
    assert_array_equal(np.array([m.effort for m in joints]), ref["effort"])
    assert_array_equal([convert.ns_from_stamp(m.header.stamp) for m in joints],
                       np.arange(STEPS + 1) * 1_000_000)
    estimates = [convert.vector_from_multiarray(m, 5) for m in seen[topics.ESTIMATES]]
    assert_array_equal(np.array(estimates), ref["a_hat"])


def test_nodes_on_sim_time_take_the_step_time_without_a_clock_subscription(context):
    """use_sim_time: each node is at the time of the step it last took (graph.sim_clock),
    from the stamps it reads anyway; a user's node on sim time gets it from /clock."""
    sim_time = Parameter("use_sim_time", value=True)
    plant = PlantNode(context=context, parameter_overrides=[Parameter("steps", value=STEPS),
                                                            sim_time])
    ocean = OceanNode(context=context, parameter_overrides=[sim_time])
    controller = ControllerNode(context=context, parameter_overrides=[sim_time])
    user = Node("user_node", context=context, parameter_overrides=[sim_time])
    executor = SingleThreadedExecutor(context=context)
    nodes = (plant, ocean, controller, user)
    for node in nodes:
        executor.add_node(node)
    last_ns = STEPS * 1_000_000
    try:
        spin_until(executor, plant, lambda: plant.done and all(
            n.get_clock().now().nanoseconds == last_ns for n in nodes), 20.0)
        readers = {i.node_name for i in user.get_subscriptions_info_by_topic(topics.CLOCK)}
        assert readers == {"ocean", "user_node"}  # the ocean's input; the user's TimeSource
        # Off, the node has wall time; on again, the step's time, still with no subscription.
        controller.set_parameters([Parameter("use_sim_time", value=False)])
        assert controller.get_clock().now().nanoseconds > 1_000_000_000 * 1_000_000_000
        controller.set_parameters([sim_time])
        assert controller.get_clock().now().nanoseconds == last_ns
        readers = {i.node_name for i in user.get_subscriptions_info_by_topic(topics.CLOCK)}
        assert "controller" not in readers
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
