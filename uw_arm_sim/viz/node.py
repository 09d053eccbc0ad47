"""The viz node: the running arm as a visualization_msgs/MarkerArray RViz and Foxglove draw.

It reads one per-step topic, /joint_states, with a best-effort, keep-last-1 reader (a
reader that never holds a writer back: lockstep does not wait for it) that nothing
spins: ``rate`` times a second of wall time it takes the newest message, as serialized
bytes, and publishes on /viz/markers, in the ``world`` frame and stamped with that
message's stamp (sim time), the scene of uw_arm_sim.viz.markers. The rest it computes
from q and the stamp (every further reader would cost the graph CPU on each step): the
links as cylinders of their radii and the joints, the actual trail over the last
``trail`` s of sim time, the desired end-effector path over the same span from the
controller's trajectory, the water velocity arrows at the hydro points and the surface
patch of the ocean's wave (the ocean's and the controller's parameters read from
/parameter_events; a Gauss-Markov current drawn as its mean). TF is not published:
tf2_msgs is not on PyPI.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import Marker, MarkerArray

from uw_arm_sim.graph import convert, params, topics
from uw_arm_sim.graph.qos import latched_qos, qos_for
from uw_arm_sim.graph.runtime import run_node, take_waiting, wait_for_acks
from uw_arm_sim.viz import markers, scene

#: use_sim_time off, whatever the command line says (no /clock reader)
WALL_TIME = Parameter("use_sim_time", value=False)
#: A reader that keeps only the newest message and acknowledges nothing.
LATEST = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                    reliability=ReliabilityPolicy.BEST_EFFORT)


def marker_msg(m: markers.Marker, stamp: Any) -> Marker:
    """A visualization_msgs/Marker of ``m``, stamped ``stamp``."""
    msg = Marker()
    msg.header.frame_id = markers.FRAME
    msg.header.stamp = stamp
    msg.ns, msg.id, msg.type, msg.action = m.ns, m.id, m.type, Marker.ADD
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, m.position)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = map(float, m.orientation)
    msg.scale.x, msg.scale.y, msg.scale.z = map(float, m.scale)
    msg.color.r, msg.color.g, msg.color.b, msg.color.a = map(float, m.color)
    # plain floats first: four times faster than numpy scalars through the setters
    msg.points = [Point(x=x, y=y, z=z) for x, y, z in np.asarray(m.points, float).tolist()]
    return msg


def marker_array(specs: list[markers.Marker], stamp: Any) -> MarkerArray:
    return MarkerArray(markers=[marker_msg(m, stamp) for m in specs])


def joint_positions(msg: Any, names: tuple[str, ...]) -> np.ndarray | None:
    """The message's positions in the order of ``names`` (None if it names others)."""
    values = np.asarray(msg.position, dtype=np.float64)
    got = list(msg.name)
    if not got:
        return values if len(values) == len(names) else None
    if sorted(got) != sorted(names) or len(values) != len(got):
        return None
    return values[[got.index(j) for j in names]]


#: the node's parameters, as declared (name, default, descriptor)
RATE: params.Declared = ("rate", 30.0, ParameterDescriptor(
    description="markers published per second of wall time, Hz",
    floating_point_range=[FloatingPointRange(from_value=0.1, to_value=1000.0)],
    read_only=True))
TRAIL: params.Declared = ("trail", 3.0, ParameterDescriptor(
    description="sim time the desired path and the actual trail span, s",
    floating_point_range=[FloatingPointRange(from_value=0.0, to_value=3600.0)],
    read_only=True))


class VizNode(Node):
    """Publishes the arm's scene for RViz and Foxglove at a wall-time rate."""

    def __init__(self, name: str = "viz", **kwargs: Any) -> None:
        # Sim time would subscribe to /clock, a message every step; the node stamps with
        # /joint_states' stamps and ticks on wall time, so it needs no clock of sim time.
        super().__init__(name, **kwargs)
        self.set_parameters([WALL_TIME])
        rate = self.declare_parameter(*RATE).value
        self.trail_s = float(self.declare_parameter(*TRAIL).value)
        self.latest: dict[str, bytes] = {}
        self.ocean_values: dict[str, Any] = {}
        self.controller_values: dict[str, Any] = {}
        self.arm: scene.Arm | None = None
        self.described = False
        self.last_stamp_ns: int | None = None
        self.trail: deque[tuple[int, np.ndarray]] = deque()
        self.speed = 0.0  # the largest water speed seen, m/s: the arrows' scale
        # The per-step readers sit on a node no executor spins: no wake-up per message;
        # each tick takes the newest each holds (take_latest).
        self.readers = Node("_viz_readers", context=self.context)
        self.readers.set_parameters([WALL_TIME])
        # relative names: under -r __ns:=/NAME the node follows that namespace's graph
        self.subs = [self.readers.create_subscription(_TYPES[topic], topics.relative(topic),
                                                      self._keep(topic), LATEST, raw=True)
                     for topic in _TYPES]
        self.create_subscription(String, topics.relative(topics.ARM_DESCRIPTION),
                                 self.on_description, latched_qos())
        self.create_subscription(ParameterEvent, topics.PARAMETER_EVENTS, self.on_event,
                                 qos_for(topics.PARAMETER_EVENTS))
        self.pub = self.create_publisher(MarkerArray, topics.relative(topics.VIZ_MARKERS), 10)
        self.timer = self.create_timer(1.0 / rate, self.tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"publishing {self.what} at {rate:g} Hz of wall time")

    #: what the node publishes, for its log
    what = topics.VIZ_MARKERS

    def take_latest(self) -> None:
        """Keep the newest message each per-step reader holds."""
        for sub in self.subs:
            take_waiting(sub)

    def destroy_node(self) -> None:
        self.readers.destroy_node()
        super().destroy_node()

    def _keep(self, topic: str) -> Any:
        def keep(data: bytes) -> None:
            self.latest[topic] = data
        return keep

    def on_description(self, msg: String) -> None:
        self.arm = scene.run_arm({"arm_description": msg.data})
        self.described = True

    def on_event(self, msg: ParameterEvent) -> None:
        scene.apply_parameter_event(self.ocean_values, msg)
        scene.apply_parameter_event(self.controller_values, msg, "controller")

    def _arm(self, n: int) -> scene.Arm | None:
        if self.arm is None and n == len(topics.JOINT_NAMES):
            self.arm = scene.run_arm({})  # the paper case's plant publishes no description
        return self.arm if self.arm is not None and self.arm.model.dof == n else None

    def scene_now(self) -> tuple[list[markers.Marker], Any] | None:
        """The markers of the newest state taken, and its stamp; None before one."""
        data = self.latest.get(topics.JOINT_STATES)
        if data is None:
            return None
        state = deserialize_message(data, JointState)
        arm = self._arm(len(state.position))
        if arm is None:
            return None
        names = arm.model.description.joint_names
        q = joint_positions(state, names)
        if q is None:
            return None
        ns = convert.ns_from_stamp(state.header.stamp)
        t = ns / 1e9
        self._remember(self.trail, ns, scene.end_effector(q, arm))
        ocean = scene.ocean_of(self.ocean_values)
        water = scene.water_at(q, arm, t, ocean)
        self.speed = max(self.speed, float(np.max(np.linalg.norm(water[1], axis=-1))))
        times = np.linspace(self.trail[0][0] / 1e9, t, PATH_POINTS)
        qd = scene.desired_joints(times, arm, self.described, self.controller_values)
        specs = markers.scene_markers(
            q, arm, t, ocean,
            desired_path=None if qd is None else scene.end_effector(qd, arm),
            trail=np.array([p for _, p in self.trail]), water=water,
            water_scale=markers.arrow_scale(arm, self.speed))
        return specs, state.header.stamp

    def _remember(self, points: deque[tuple[int, np.ndarray]], ns: int, p: np.ndarray) -> None:
        if points and ns < points[-1][0]:
            points.clear()  # a new run (sim time went back)
        if not points or ns > points[-1][0]:
            points.append((ns, p))
        while points and points[-1][0] - points[0][0] > self.trail_s * 1e9:
            points.popleft()

    def tick(self) -> None:
        self.take_latest()
        got = self.scene_now()
        if got is None:
            return
        specs, stamp = got
        ns = convert.ns_from_stamp(stamp)
        if ns == self.last_stamp_ns:
            return  # nothing moved since the last markers (a paused or ended run)
        self.last_stamp_ns = ns
        self.pub.publish(marker_array(specs, stamp))

    def wait_for_acks(self, timeout: float = 5.0) -> None:
        wait_for_acks((self.pub,), timeout, self.get_logger())


class LiveNode(VizNode):
    """The viz node's scene and the latest joint states, estimates and tracking error,
    logged to the Foxglove channels of uw_arm_sim.viz.live instead of published."""

    what = "the scene and the latest states to Foxglove"

    def __init__(self, make_channels: Any, rate: float = 30.0, **kwargs: Any) -> None:
        super().__init__("uwarm_live", parameter_overrides=[Parameter("rate", value=rate)],
                         **kwargs)
        self.make_channels = make_channels
        self.channels: Any = None
        self.subs.append(self.readers.create_subscription(
            Float64MultiArray, topics.relative(topics.ESTIMATES), self._keep(topics.ESTIMATES),
            LATEST, raw=True))

    def tick(self) -> None:
        self.take_latest()
        got = self.scene_now()
        if got is None or self.arm is None:
            return
        specs, stamp = got
        ns = convert.ns_from_stamp(stamp)
        if ns == self.last_stamp_ns:
            return
        self.last_stamp_ns = ns
        estimates = self.latest.get(topics.ESTIMATES)
        values = convert.vector_from_multiarray(
            deserialize_message(estimates, Float64MultiArray)) if estimates else None
        if self.channels is None:
            label = convert.vector_label(deserialize_message(estimates, Float64MultiArray)) \
                if estimates else ""
            self.estimate_names = label.split(",") if label else list(topics.ESTIMATE_LABELS)
            self.channels = self.make_channels(self.estimate_names)
        state = deserialize_message(self.latest[topics.JOINT_STATES], JointState)
        self.channels.log_joints(ns, list(state.name), state.position, state.velocity,
                                 state.effort)
        if values is not None and len(values) == len(self.estimate_names):
            self.channels.log_estimates(ns, self.estimate_names, values)
        qd = scene.desired_joints(ns / 1e9, self.arm, self.described, self.controller_values)
        if qd is not None and self.trail:
            self.channels.log_error(ns, float(np.linalg.norm(
                self.trail[-1][1] - scene.end_effector(qd, self.arm))))
        self.channels.log_scene(ns, specs)


#: the per-step topics read: only /joint_states (each reader costs lockstep CPU)
_TYPES = {topics.JOINT_STATES: JointState}
#: points of the desired path drawn over the trail's span
PATH_POINTS = 100


def usage() -> str:
    """``viz --help``: what the node is, and every parameter it declares."""
    return params.usage("viz", __doc__.split("\n\n")[0], [("the viz node's parameters",
                                                            [RATE, TRAIL])])


def main(args: list[str] | None = None) -> int:
    return run_node("viz", VizNode, args, usage=usage)
