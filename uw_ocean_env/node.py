"""The ocean node: the water's velocity where the plant asks, at the plant's time.

It pairs the k-th /clock with the k-th /plant/hydro_points (both carry one
message per step, in order) and answers with /ocean/current and
/ocean/wave_velocity at those points (uw_ocean_env.ocean).

The current is that of an ``ocean.CurrentProcess``, advanced once per answered
step by the step's sim time (t_k - t_{k-1}, from the /clock nanoseconds), as the
one-process reference (uw_arm_sim.experiment.closed_loop) advances it; steady by default.
A live parameter change keeps the process's state: the new mean, time constant,
sigma and clip act from the next step on, and a new seed restarts the noise from
that seed (ocean.CurrentProcess.set_params).
"""
from __future__ import annotations

from collections import deque

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.graph import cdr, convert, params, topics
from uw_arm_sim.graph.params import (
    dataclass_names,
    declare_dataclass,
    declare_min_subscriptions,
    on_valid_change,
    refuse_undeclared,
)
from uw_arm_sim.graph.qos import graph_qos, readers_needed
from uw_arm_sim.graph.runtime import TopicErrors, run_node, wait_for_acks, when_matched
from uw_arm_sim.graph.sim_clock import StepClock
from uw_ocean_env import ocean

#: Beyond this a hydro point is absurd, not a point of the arm (m).
MAX_DISTANCE = 1e4


class OceanNode(Node):
    """Waves and current (MODEL.md 3) answering the plant step by step."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ocean", **kwargs)
        self.step_clock = StepClock(self)  # on sim time, from the /clock it answers
        self.input_error = TopicErrors(self.get_logger())
        self.params = declare_dataclass(self, ocean.OceanParams)
        ocean.check_unbroken(self.params)
        self.current = ocean.CurrentProcess(self.params)
        self.last_ns: int | None = None  #: the sim time of the last answered step
        # The current and the waves may change on the running graph, from the next step on.
        on_valid_change(self, ocean.OceanParams, dataclass_names(ocean.OceanParams),
                        self.apply_params, ocean.check_unbroken)

        qos = graph_qos()
        self.pub_current = self.create_publisher(
            Float64MultiArray, topics.relative(topics.OCEAN_CURRENT), qos)
        self.pub_wave = self.create_publisher(
            Float64MultiArray, topics.relative(topics.OCEAN_WAVE_VELOCITY), qos)
        self.packers: dict[int, cdr.MultiArrayPacker] = {}  #: points layouts, by P
        self.points_layout: cdr.MultiArrayReader | None = None
        self.times: deque[int] = deque()  #: ns
        self.points: deque[np.ndarray] = deque()
        # The plant's steps are taken once the answers reach the plant (and a recorder).
        self.min_subscriptions = declare_min_subscriptions(self)
        refuse_undeclared(self)  # every parameter is declared: any other one is a mistake
        # The inputs are read from the start and answered once the answers reach the
        # plant (and a recorder): what comes before waits in self.times and self.points.
        self.answering = False
        # /clock first: the plant matches it before /plant/hydro_points.
        # Serialized in and out (uw_arm_sim.graph.cdr): no message objects on the hot path.
        self.create_subscription(Clock, topics.relative(topics.CLOCK), self.on_clock, qos,
                                 raw=True)
        self.create_subscription(Float64MultiArray, topics.relative(topics.HYDRO_POINTS),
                                 self.on_points, qos, raw=True)
        answers = {topics.OCEAN_CURRENT: self.pub_current,
                   topics.OCEAN_WAVE_VELOCITY: self.pub_wave}
        when_matched(self, {pub: readers_needed(topic, self.min_subscriptions)
                            for topic, pub in answers.items()}, self.start_answering)

    def start_answering(self) -> None:
        """The answers reach every reader they need: answer what came meanwhile."""
        self.answering = True
        self.answer()

    def on_clock(self, data: bytes) -> None:
        try:
            stamp = cdr.parse_clock(data).clock
        except ValueError as err:
            self.input_error(topics.CLOCK, f"dropped message: {err}")
            return
        self.times.append(convert.ns_from_stamp(stamp))
        self.step_clock.set(self.times[-1])
        self.answer()

    def on_points(self, data: bytes) -> None:
        # The layout of the last points taken, read at once; None: parsed in full.
        flat = self.points_layout.data(data) if self.points_layout is not None else None
        try:
            if flat is not None:
                points = flat.reshape(-1, 3)
            else:
                points = convert.points_from_multiarray(cdr.parse_multiarray(data))
                self.points_layout = cdr.MultiArrayReader(self.packer(len(points)),
                                                          points.size)
            if not np.all(np.isfinite(points)):
                raise ValueError("non-finite point")
            if np.max(np.abs(points), initial=0.0) > MAX_DISTANCE:
                raise ValueError(f"absurd point: beyond {MAX_DISTANCE:g} m from the origin")
        except ValueError as err:
            self.input_error(topics.HYDRO_POINTS, f"dropped message: {err}")
            return
        self.points.append(points)
        self.answer()

    def apply_params(self, params: ocean.OceanParams) -> None:
        self.params = params
        self.current.set_params(params)
        self.get_logger().info(f"ocean parameters now {params}")

    def answer(self) -> None:
        while self.answering and self.times and self.points:
            ns, points = self.times.popleft(), self.points.popleft()
            t = ns / 1e9
            if self.last_ns is None or ns >= self.last_ns:
                if self.last_ns is not None:  # step 0 is the state 0
                    self.current.advance((ns - self.last_ns) / 1e9)
                self.last_ns = ns
            else:
                self.input_error(topics.CLOCK, f"time went back from {self.last_ns} to {ns} "
                                 "ns; the current holds its value")
            pack = self.packer(len(points))
            self.pub_current.publish(pack.pack(ocean.uniform_current(points,
                                                                     self.current.value())))
            self.pub_wave.publish(pack.pack(ocean.wave_velocity(points, t, self.params)))

    def packer(self, n_points: int) -> cdr.MultiArrayPacker:
        """The points layout of ``n_points`` (made once): the plant's and the answers'."""
        pack = self.packers.get(n_points)
        if pack is None:
            pack = self.packers[n_points] = cdr.points_packer(n_points)
        return pack

    def wait_for_acks(self, timeout: float = 5.0) -> None:
        wait_for_acks((self.pub_current, self.pub_wave), timeout, self.get_logger())


def usage() -> str:
    """``ocean --help``: what the ocean is, and every parameter it declares."""
    return params.usage("ocean", __doc__.split("\n\n")[0], [
        ("the ocean's own parameter", [params.MIN_SUBSCRIPTIONS]),
        ("the sea (OceanParams; live: from the next step on)",
         params.dataclass_declarations(ocean.OceanParams)),
    ])


def main(args=None) -> int:
    return run_node("ocean", OceanNode, args, usage=usage)
