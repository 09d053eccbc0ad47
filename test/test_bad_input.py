"""Bad input is refused with a reason, and the graph keeps running (issue: faults).

Each case sends one bad message to one node's subscriber, then a good one: the
node must log one error on /rosout naming the topic and what was wrong, drop the
bad message, stay finite, and handle the good message that follows. Bad
parameters are refused at start and at runtime with the reason.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import graph_qos
from uw_arm_sim.plant.node import PlantNode
from uw_ocean_env.node import OceanNode

ROSOUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def vector(values, label=convert.EFFORT_LABEL):
    return convert.multiarray_from_vector(np.asarray(values, float), label, Float64MultiArray)


def raw_array(data, dims=(), offset=0):
    msg = Float64MultiArray(data=[float(v) for v in data])
    msg.layout.dim = [MultiArrayDimension(label=lbl, size=n, stride=s) for lbl, n, s in dims]
    msg.layout.data_offset = offset
    return msg


def points(values):
    return convert.multiarray_from_points(np.asarray(values, float), Float64MultiArray)


def joints(names=topics.JOINT_NAMES, q=(0.1, 0.2), dq=(0.0, 0.0), stamp_ns=0):
    msg = JointState(name=list(names), position=[float(v) for v in q],
                     velocity=[float(v) for v in dq])
    msg.header.stamp = convert.stamp_from_ns(stamp_ns, type(msg.header.stamp))
    return msg


GOOD_POINTS = [[0.25, 0.0, -5.0], [0.7, 0.0, -5.0]]
NAN, INF = math.nan, math.inf

#: (case id, topic, bad message, words the error must contain)
PLANT_CASES = [
    ("effort-too-long", topics.EFFORT_COMMANDS, raw_array([1, 2, 3]), "2 entries"),
    ("effort-too-short", topics.EFFORT_COMMANDS, raw_array([1]), "2 entries"),
    ("effort-nan", topics.EFFORT_COMMANDS, vector([NAN, 0]), "non-finite"),
    ("effort-inf", topics.EFFORT_COMMANDS, vector([0, INF]), "non-finite"),
    ("effort-absurd", topics.EFFORT_COMMANDS, vector([1e9, 0]), "beyond the limit"),
    ("effort-layout-size", topics.EFFORT_COMMANDS,
     raw_array([1, 2], [("joint1,joint2", 3, 3)]), "layout"),
    ("effort-wrong-label", topics.EFFORT_COMMANDS, raw_array([1, 2], [("x,y", 2, 2)]),
     "label"),
    ("effort-offset", topics.EFFORT_COMMANDS, raw_array([1, 2], offset=1), "data_offset"),
    ("current-one-point", topics.OCEAN_CURRENT, points([[0.5, 0, 0]]), "expected 2 points"),
    ("current-nan", topics.OCEAN_CURRENT, points([[NAN, 0, 0], [0, 0, 0]]), "non-finite"),
    ("current-absurd", topics.OCEAN_CURRENT, points([[1e5, 0, 0], [0, 0, 0]]),
     "beyond the limit"),
    ("current-no-layout", topics.OCEAN_CURRENT, raw_array([0.5] * 6), "2 dims"),
    ("wave-layout-mismatch", topics.OCEAN_WAVE_VELOCITY,
     raw_array([0.0] * 6, [("point", 3, 9), ("axis", 3, 3)]), "layout"),
    ("wave-inf", topics.OCEAN_WAVE_VELOCITY, points([[0, 0, INF], [0, 0, 0]]), "non-finite"),
]

CONTROLLER_CASES = [
    ("joints-wrong-names", joints(names=("a", "b")), "joint names"),
    ("joints-wrong-order", joints(names=("joint2", "joint1")), "joint names"),
    ("joints-three-positions", joints(q=(0.1, 0.2, 0.3)), "2 positions"),
    ("joints-no-velocity", joints(dq=()), "2 velocities"),
    ("joints-nan", joints(q=(NAN, 0.0)), "non-finite"),
    ("joints-inf", joints(dq=(0.0, -INF)), "non-finite"),
    ("joints-absurd", joints(q=(1e7, 0.0)), "absurd"),
]

OCEAN_CASES = [
    ("points-nan", points([[NAN, 0, -5], [0, 0, -5]]), "non-finite"),
    ("points-absurd", points([[1e9, 0, -5], [0, 0, -5]]), "absurd"),
    ("points-bad-labels", raw_array([0.0] * 6, [("p", 2, 6), ("xyz", 3, 3)]), "labels"),
    ("points-size-mismatch", raw_array([0.0] * 5, [("point", 2, 6), ("axis", 3, 3)]),
     "layout"),
]


class Harness:
    """The node under test, a stranger publishing to it, and a probe on /rosout."""

    def __init__(self, context, node):
        self.node = node
        self.stranger = Node("stranger", context=context)
        self.logs: list[Log] = []
        self.outputs: list = []
        self.stranger.create_subscription(Log, "/rosout", self.logs.append, ROSOUT_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.executor.add_node(self.stranger)
        self.pubs: dict[str, object] = {}

    def publisher(self, topic, msg_type):
        if topic not in self.pubs:
            self.pubs[topic] = self.stranger.create_publisher(msg_type, topic, graph_qos())
        return self.pubs[topic]

    def listen(self, topic, msg_type):
        self.stranger.create_subscription(msg_type, topic, self.outputs.append, graph_qos())

    def spin_until(self, condition, deadline_s=10.0):
        deadline = time.monotonic() + deadline_s
        while not condition():
            assert time.monotonic() < deadline, "condition not met before the deadline"
            tick = getattr(self.node, "tick", None)
            wait = tick() if tick is not None and not self.node.done else 0.02
            self.executor.spin_once(timeout_sec=min(wait, 0.02))

    def errors_about(self, topic):
        return [m.msg for m in self.logs
                if m.level >= Log.ERROR and m.name == self.node.get_name() and topic in m.msg]

    def close(self):
        self.executor.shutdown()
        self.stranger.destroy_node()
        self.node.destroy_node()


def started_plant(context, *overrides: Parameter) -> Harness:
    """A plant (100 steps, ``overrides`` applied) with its peers' topics, past step 0."""
    plant = PlantNode(context=context, parameter_overrides=[
        Parameter("steps", value=100), Parameter("peer_timeout", value=30.0),
        Parameter("start_timeout", value=30.0), *overrides])
    h = Harness(context, plant)
    for topic in (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY):
        h.publisher(topic, Float64MultiArray)
    h.listen(topics.JOINT_STATES, JointState)
    # The plant starts once /plant/hydro_points has a reader too, and each publisher of
    # an input (the stranger, as ocean and controller) reads what it answers.
    h.stranger.create_subscription(Float64MultiArray, topics.HYDRO_POINTS, lambda _: None,
                                   graph_qos())
    h.stranger.create_subscription(Clock, topics.CLOCK, lambda _: None, graph_qos())
    h.spin_until(lambda: plant.started and h.outputs)
    return h


@pytest.fixture
def plant_harness(context):
    h = started_plant(context)
    yield h
    h.close()


def send_good_step(h):
    h.publisher(topics.EFFORT_COMMANDS, Float64MultiArray).publish(vector([0.5, -0.5]))
    for topic in (topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY):
        h.publisher(topic, Float64MultiArray).publish(points([[0.1, 0, 0], [0.1, 0, 0]]))


@pytest.mark.parametrize(("case", "topic", "bad", "words"), PLANT_CASES,
                         ids=[c[0] for c in PLANT_CASES])
def test_plant_refuses_bad_input_and_keeps_stepping(plant_harness, case, topic, bad, words):
    h, plant = plant_harness, plant_harness.node
    h.publisher(topic, Float64MultiArray).publish(bad)
    h.spin_until(lambda: h.errors_about(topic))
    (error,) = h.errors_about(topic)
    assert words in error, error
    assert plant.k == 0 and np.all(np.isfinite(plant.x))
    send_good_step(h)
    h.spin_until(lambda: plant.k == 1)
    assert np.all(np.isfinite(plant.x)) and np.any(plant.x[2:] != 0.0)


def test_plant_refuses_a_second_message_for_the_same_step(plant_harness):
    h, plant = plant_harness, plant_harness.node
    pub = h.publisher(topics.EFFORT_COMMANDS, Float64MultiArray)
    pub.publish(vector([0.5, -0.5]))
    pub.publish(vector([0.7, -0.7]))
    h.spin_until(lambda: h.errors_about(topics.EFFORT_COMMANDS))
    assert "second message for step 0" in h.errors_about(topics.EFFORT_COMMANDS)[0]
    for topic in (topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY):
        h.publisher(topic, Float64MultiArray).publish(points([[0, 0, 0], [0, 0, 0]]))
    h.spin_until(lambda: plant.k == 1)
    assert plant.effort.tolist() == [0.5, -0.5]  # the first command of the step, not the second


@pytest.mark.parametrize(("case", "bad", "words"), CONTROLLER_CASES,
                         ids=[c[0] for c in CONTROLLER_CASES])
def test_controller_refuses_bad_joint_states(context, case, bad, words):
    h = Harness(context, ControllerNode(context=context))
    try:
        h.listen(topics.EFFORT_COMMANDS, Float64MultiArray)
        pub = h.publisher(topics.JOINT_STATES, JointState)
        h.spin_until(lambda: pub.get_subscription_count() >= 1)
        pub.publish(bad)
        h.spin_until(lambda: h.errors_about(topics.JOINT_STATES))
        (error,) = h.errors_about(topics.JOINT_STATES)
        assert words in error, error
        assert h.outputs == []  # no command from a bad state
        pub.publish(joints())
        h.spin_until(lambda: len(h.outputs) == 1)
        assert np.all(np.isfinite(h.outputs[0].data))
        assert np.all(np.isfinite(h.node.a_hat))
    finally:
        h.close()


@pytest.mark.parametrize(("case", "bad", "words"), OCEAN_CASES, ids=[c[0] for c in OCEAN_CASES])
def test_ocean_refuses_bad_points(context, case, bad, words):
    from rosgraph_msgs.msg import Clock

    h = Harness(context, OceanNode(context=context))
    try:
        h.listen(topics.OCEAN_WAVE_VELOCITY, Float64MultiArray)
        # The ocean takes inputs once both its answers have a reader (the plant's part).
        h.stranger.create_subscription(Float64MultiArray, topics.OCEAN_CURRENT, lambda _: None,
                                       graph_qos())
        clock = h.publisher(topics.CLOCK, Clock)
        pts = h.publisher(topics.HYDRO_POINTS, Float64MultiArray)
        h.spin_until(lambda: pts.get_subscription_count() >= 1)
        pts.publish(bad)
        h.spin_until(lambda: h.errors_about(topics.HYDRO_POINTS))
        (error,) = h.errors_about(topics.HYDRO_POINTS)
        assert words in error, error
        clock.publish(Clock())
        pts.publish(points(GOOD_POINTS))
        h.spin_until(lambda: len(h.outputs) == 1)
        assert convert.points_from_multiarray(h.outputs[0]).shape == (2, 3)
    finally:
        h.close()


START_CASES = [
    ("negative-mass", PlantNode, Parameter("m1", value=-8.0), "m1"),
    ("zero-step", PlantNode, Parameter("dt", value=0.0), "dt"),
    ("negative-drag", PlantNode, Parameter("b1", value=-1.17), "b1"),
    ("bad-timing", PlantNode, Parameter("timing", value="sometimes"), "timing"),
    ("negative-gain", ControllerNode, Parameter("K_D", value=[-50.0, 50.0]), "K_D"),
    ("unknown-mode", ControllerNode, Parameter("mode", value="psychic"), "mode"),
    ("zero-wave-length", OceanNode, Parameter("wave_length", value=0.0), "wave_length"),
    ("negative-depth", OceanNode, Parameter("depth", value=-5.0), "depth"),
    ("breaking-wave", OceanNode, Parameter("wave_amplitude", value=2.0), "breaks"),
    ("wave-too-high-for-depth", OceanNode, Parameter("depth", value=1.2), "breaks in depth"),
]


@pytest.mark.parametrize(("case", "node_cls", "param", "words"), START_CASES,
                         ids=[c[0] for c in START_CASES])
def test_bad_parameters_are_refused_at_start(context, case, node_cls, param, words):
    from rclpy.exceptions import ParameterException

    # the dataclass's refusal, or rclpy's of a value beyond the descriptor's range
    # (negative-depth): each is one line and exit 2 from main (test_executables.py)
    with pytest.raises((ValueError, ParameterException), match=words):
        node_cls(context=context, parameter_overrides=[param])


RUNTIME_CASES = [
    ("negative-gain", ControllerNode, Parameter("K", value=[-10.0, 10.0]), "K"),
    ("zero-eps", ControllerNode, Parameter("eps", value=0.0), "eps"),
    ("zero-wave-length", OceanNode, Parameter("wave_length", value=0.0), "wave_length"),
    ("nan-current", OceanNode, Parameter("current", value=[math.nan, 0.0, 0.0]), "current"),
    ("breaking-wave", OceanNode, Parameter("wave_amplitude", value=0.8), "breaks"),
]


@pytest.mark.parametrize(("case", "node_cls", "param", "words"), RUNTIME_CASES,
                         ids=[c[0] for c in RUNTIME_CASES])
def test_bad_parameters_are_refused_at_runtime(context, case, node_cls, param, words):
    node = node_cls(context=context)
    try:
        before = node.params
        (result,) = node.set_parameters([param])
        assert not result.successful
        assert words in result.reason
        assert node.params == before
    finally:
        node.destroy_node()


def test_good_parameter_changes_take_effect(context):
    ocean, controller = OceanNode(context=context), ControllerNode(context=context)
    try:
        assert ocean.set_parameters([Parameter("current", value=[1.0, 0.5, 0.0])])[0].successful
        assert ocean.params.current == (1.0, 0.5, 0.0)
        assert controller.set_parameters([Parameter("K_D", value=[80.0, 60.0])])[0].successful
        assert controller.params.K_D == (80.0, 60.0)
    finally:
        ocean.destroy_node()
        controller.destroy_node()
