"""The recorder node: what ``ros2 bag record`` does for the graph, in sim time.

It subscribes to the contract's topics (serialized, no deserialization) and
appends each message to a rosbag2/MCAP bag as it arrives. Log times are sim
time: a JointState's header stamp, /clock's value, for /parameter_events the
latest /clock received (their stamps are in their senders' clocks), and for the stampless
Float64MultiArray topics the time of their step: the n-th message of such a
topic belongs to step n (CONTRACT.md), so it gets the n-th /clock value. The
controller's (/arm/effort_commands, /controller/estimates) get the stamp of the
n-th /controller/desired_joint_states instead, the state they answer: a controller
that answers the newest state (real-time timing, a replacement controller) answers
not every step. Pairing by index rather than taking the latest time seen keeps the
time right even when DDS delivers a step's messages out of order across topics.
The latched /plant/arm_description (one message per run, published before step 0;
transient local, so the recorder gets it however late it matches) is timed the
same way: it is the first message of its topic, so it gets t_0.

On SIGINT/SIGTERM (or :meth:`Recorder.drain_and_close`) it keeps taking
messages until the graph has been quiet for ``drain_quiet_s`` with no graph
publisher left, or for ``drain_linger_s`` while some are still there (a sample
lost on the way comes again only at the writer's next heartbeat: up to 3 s
later with Fast DDS's defaults, a user's own node's; 0.1 s on the nodes' profile),
then closes the bag, so every message the publishers sent is in it.

At close it writes its verdict into the bag's metadata.yaml (custom_data,
integrity.judge): per graph topic what it holds of what was published, the messages the
middleware reported lost, the plant's timing (asked of the node that publishes /clock);
a topic short of what was published, or any loss, makes the bag incomplete: a failed run
(docs/faults.md).

While recording it takes messages in turns ``take_period_s`` apart: it sleeps, then
takes everything that came meanwhile. Fast DDS goes on delivering into the readers'
histories in between (their depth holds seconds of steps), so nothing is lost, and the
recorder's thread is not woken for each of a step's nine messages, which costs the
whole graph CPU (benchmarks/lockstep.py). 0 takes each message as it comes.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import rclpy
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from uw_arm_sim.bag import integrity
from uw_arm_sim.bag.bagio import BagWriter, cdr_stamp_ns, offered_qos
from uw_arm_sim.graph import cdr, middleware, realtime, teardown, topics
from uw_arm_sim.graph.convert import message_class
from uw_arm_sim.graph.params import Declared, asks_for_help, refusal, refuse_undeclared
from uw_arm_sim.graph.params import usage as usage_text
from uw_arm_sim.graph.qos import qos_for
from uw_arm_sim.graph.runtime import (
    EXIT_BAD_PARAMETER,
    WAIT_LOG_PERIOD_S,
    fast_executor,
    take_waiting,
)
from uw_arm_sim.graph.runtime import init as runtime_init
from uw_arm_sim.graph.sim_clock import StepClock

#: s: stop requests this close to the first one are the same request (one Ctrl-C).
SAME_STOP_S = 0.5
#: s between looks for a shared-memory port Fast DDS made again under the recorder
#: (middleware.replaced_shm_ports: one read of /proc/self/maps, 2-4 ms of CPU here)
PORT_CHECK_S = 1.0

#: A fault to make on purpose, for the tests of a failed run: "TOPIC:N", the recorder
#: takes no message of TOPIC after its N-th, as a writer lost on the way leaves a bag
DROP_VARIABLE = "UWARM_RECORDER_DROP"

#: s between asks for the plant's timing parameter, until one is answered
TIMING_ASK_S = 0.5

#: The plant's topics, and those its peers answer it on (CONTRACT.md, Lockstep order).
PLANT_TOPICS = (topics.CLOCK, topics.JOINT_STATES, topics.HYDRO_POINTS,
                topics.ACTUAL_PARAMETERS, topics.ARM_DESCRIPTION)
ANSWER_TOPICS = (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY)

#: Topics whose CDR starts with a builtin_interfaces/Time (a Header or Clock) in sim time.
STAMPED_TOPICS = (topics.CLOCK, topics.JOINT_STATES, topics.DESIRED_JOINT_STATES)

#: The controller's stampless topics: the n-th message answers the state that the n-th
#: /controller/desired_joint_states is stamped with (CONTRACT.md, Recordings).
ANSWERED_WITH_DESIRED = (topics.EFFORT_COMMANDS, topics.ESTIMATES)


def _seconds(description: str, low: float, high: float,
             read_only: bool = False) -> ParameterDescriptor:
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE,
        description=description,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high)],
        read_only=read_only,
    )

#: The recorder's parameters that apply live (validated by their ranges); the others are
#: read-only.
LIVE_PARAMETERS = ("drain_quiet_s", "drain_linger_s", "drain_timeout_s", "take_period_s")

#: Every parameter the recorder declares.
OWN: dict[str, Declared] = {d[0]: d for d in (
    ("bag_path", "", ParameterDescriptor(
        description="the bag directory to write (required; read-only: set at start)",
        read_only=True)),
    ("topics", list(topics.RECORDED_TOPICS), ParameterDescriptor(
        description="the topics to record, as the graph names them at the root; each is "
        "read in the recorder's namespace (read-only: set at start)", read_only=True)),
    ("overwrite", True, ParameterDescriptor(
        description="replace an existing bag (read-only: set at start)", read_only=True)),
    ("flush_period_s", 1.0, _seconds(
        "the longest data loss if the recorder is killed, s (read-only: set at start)",
        0.01, 60.0, read_only=True)),
    ("drain_quiet_s", 0.3, _seconds("the quiet time that ends the drain at a stop, s (live)",
                                    0.01, 10.0)),
    ("drain_linger_s", 3.5, _seconds(
        "the quiet time that ends the drain while graph publishers are still matched (longer "
        "than their heartbeat period, so lost samples are repaired), s (live)", 0.01, 60.0)),
    ("drain_timeout_s", 10.0, _seconds("the longest drain, s (live)", 0.1, 600.0)),
    ("take_period_s", 0.05, _seconds(
        "the time between takes while recording: each takes what came meanwhile (0: each "
        "message as it comes), s (live)", 0.0, 1.0)),
)}


def usage() -> str:
    """``recorder --help``: what the recorder is, and every parameter it declares."""
    return usage_text("recorder", __doc__.split("\n\n")[0],
                      [("the recorder's parameters", list(OWN.values()))])


class Recorder(Node):
    """Records the graph topics to a bag; close with :meth:`drain_and_close`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        self.step_clock = StepClock(self)  # on sim time, from the /clock it records
        bag_path, wanted, overwrite, flush_period = (
            self.declare_parameter(*OWN[name]).value
            for name in ("bag_path", "topics", "overwrite", "flush_period_s"))
        for name in LIVE_PARAMETERS:
            setattr(self, name, self.declare_parameter(*OWN[name]).value)

        self.add_post_set_parameters_callback(self.on_parameters_set)
        refuse_undeclared(self)  # before the bag is touched

        if not bag_path:
            raise ValueError("parameter 'bag_path' must be a non-empty path")
        unknown = [t for t in wanted if t not in topics.RECORDED_TOPICS]
        if unknown or not wanted:
            raise ValueError(
                f"parameter 'topics' must list recorded topics "
                f"({', '.join(topics.RECORDED_TOPICS)}); "
                f"got {list(wanted)}"
            )
        self.topics = list(dict.fromkeys(wanted))
        self.bag = BagWriter(bag_path, overwrite=overwrite, flush_period_s=flush_period).open()
        for topic in self.topics:
            self.bag.add_topic(topic, topics.RECORDED_TOPICS[topic], offered_qos(topic))

        self.record_clock = topics.CLOCK in self.topics
        self.clock_ns: list[int] = []  # the n-th /clock value = t of step n
        self.desired_ns: list[int] = []  # the n-th desired stamp = t of the n-th answer
        stepped = [t for t in self.topics if t not in STAMPED_TOPICS]
        self.step_counts: dict[str, int] = {t: 0 for t in stepped}
        self.pending: dict[str, deque[bytes]] = {t: deque() for t in stepped}
        #: the times each stepped topic's n-th message takes the n-th of; the controller's
        #: are chosen at their first message (time_base)
        self.base: dict[str, list[int]] = {t: self.clock_ns for t in stepped}
        self.controller_timed = False
        self.last_rx = time.monotonic()
        self.taken = 0  # messages taken, all topics
        #: messages the drain's end found in the readers that no executor callback took
        self.unannounced = 0
        self.lost: dict[str, int] = {}  #: topic -> messages the middleware reported lost
        #: shared-memory ports made again under this recorder (check_ports)
        self.replaced_ports: list[str] = []
        #: the plant's timing ("lockstep", "realtime"), asked of it once it is matched
        self.timing: str | None = None
        self.timing_client: Any = None
        self.timing_asked: Any = None  # the pending answer
        self.stop_requested = False
        self.stop_requested_at = 0.0  # monotonic s of the first request_stop
        self.abort_drain = False

        # /clock is always taken (it times the other topics), written if asked for; so are
        # the desired states when a controller topic is recorded.
        timing = [topics.DESIRED_JOINT_STATES] if set(ANSWERED_WITH_DESIRED) & set(stepped) \
            else []
        wanted = list(dict.fromkeys([topics.CLOCK, *timing, *self.topics]))
        self.subs = [self._subscribe(t) for t in wanted if t not in PLANT_TOPICS]
        # The topics are volatile: what a peer publishes before this recorder has matched
        # it is lost to the bag. The plant's topics are subscribed to only once every
        # peer that answers the plant has been matched, so a plant that waits for this
        # recorder (min_subscriptions 2) starts after that.
        answers = [s for s in self.subs if self.graph_topic(s) in ANSWER_TOPICS]
        later = [t for t in wanted if t in PLANT_TOPICS]
        self.plant_topics_subscribed = not later  #: every topic it records is subscribed

        since = [time.monotonic()] * 2  # [first, last said]

        def subscribe_plant_topics() -> None:
            if all(sub.get_publisher_count() > 0 for sub in answers):
                self.subs += [self._subscribe(t) for t in later]
                self.plant_topics_subscribed = True
                timer.cancel()
                self.destroy_timer(timer)
                return
            now = time.monotonic()
            if now - since[1] >= WAIT_LOG_PERIOD_S:  # say what it waits for
                since[1] = now
                self.get_logger().info(
                    f"waiting {now - since[0]:.0f} s for a publisher of "
                    + ", ".join(s.topic_name for s in answers if not s.get_publisher_count())
                    + " before reading the plant's topics (their answers first: a plant "
                    "waiting for this recorder starts once it reads them)")

        timer = self.create_timer(0.01, subscribe_plant_topics,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.flush_timer = self.create_timer(self.bag.flush_period_s / 2, self.bag.flush_if_due)
        self.port_timer = self.create_timer(PORT_CHECK_S, self.check_ports,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.timing_timer = self.create_timer(TIMING_ASK_S, self.ask_timing,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.bag.path}")

    def _subscribe(self, topic: str) -> Any:
        events = SubscriptionEventCallbacks(
            message_lost=lambda info: self.on_message_lost(topic, info))
        # Relative: the recorder records its own namespace's graph (its bag names the
        # topics as at the root, graph_topic)
        return self.create_subscription(message_class(topics.RECORDED_TOPICS[topic]),
                                        topics.relative(topic), self._callback(topic),
                                        qos_for(topic), raw=True, event_callbacks=events)

    def graph_topic(self, sub: Any) -> str:
        """The graph's name (as at the root, as the bag names it) of a subscription's topic."""
        return topics.of_namespace(sub.topic_name, self.get_namespace())

    def on_message_lost(self, topic: str, info: Any) -> None:
        """The middleware says messages of ``topic`` will never come (a writer gave them
        up before this reader had them): counted, named at close."""
        self.lost[topic] = self.lost.get(topic, 0) + info.total_count_change
        self.get_logger().warning(f"{topic}: the middleware reports messages lost "
                                  f"({self.lost[topic]} so far)", throttle_duration_sec=1.0)

    def ask_timing(self) -> None:
        """Ask the node that publishes /clock (the plant) for its ``timing`` parameter:
        the verdict at close judges a lockstep run's counts by its steps."""
        if self.timing is not None:
            self.timing_timer.cancel()
            return
        if self.timing_client is None:
            writers = self.get_publishers_info_by_topic(topics.relative(topics.CLOCK))
            if not writers:
                return
            node = writers[0]
            self.timing_client = self.create_client(
                GetParameters, f"{node.node_namespace.rstrip('/')}/{node.node_name}"
                "/get_parameters")
        if self.timing_asked is not None and not self.timing_asked.done():
            return
        if not self.timing_client.service_is_ready():
            return

        def answered(future: Any) -> None:
            values = future.result().values if future.result() is not None else []
            if values and values[0].type == ParameterType.PARAMETER_STRING:
                self.timing = values[0].string_value

        self.timing_asked = self.timing_client.call_async(
            GetParameters.Request(names=["timing"]))
        self.timing_asked.add_done_callback(answered)

    def check_ports(self) -> None:
        """Warn, once a port, of a shared-memory port made again under this recorder: the
        writers that moved to the new file reach no reader here from then on."""
        new = [p for p in middleware.replaced_shm_ports() if p not in self.replaced_ports]
        if new:
            self.replaced_ports += new
            self.get_logger().warning(
                "Fast DDS made the shared-memory port " + ", ".join(new) + " again, and this "
                "recorder still maps its removed file: a port whose listener has not taken for "
                "over a second (stopped or starved) is made again by the next process that "
                "finds it not ok, and what writers that moved to the new file send from now "
                "on may never reach the bag (docs/faults.md)")

    def on_parameters_set(self, params: list[Parameter]) -> None:
        """The drain's times, live (ranges checked by rclpy); the rest is read-only."""
        for p in params:
            if p.name in LIVE_PARAMETERS:
                setattr(self, p.name, p.value)

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        take = self._taker(topic)
        wanted, _, after = os.environ.get(DROP_VARIABLE, "").rpartition(":")
        if wanted != topic or not after.isdigit():
            return take
        seen = [0]

        def dropping(data: bytes) -> None:  # the fault DROP_VARIABLE asks for
            seen[0] += 1
            if seen[0] <= int(after):
                take(data)

        self.get_logger().warning(f"{DROP_VARIABLE}: dropping every {topic} message after "
                                  f"the {after}-th, on purpose")
        return dropping

    def _taker(self, topic: str) -> Callable[[bytes], None]:
        if topic == topics.CLOCK:
            return self.on_clock
        if topic == topics.DESIRED_JOINT_STATES:
            return self.on_desired
        if topic in STAMPED_TOPICS:
            return lambda data: self.on_stamped(topic, data)
        if topic == topics.PARAMETER_EVENTS:
            return self.on_event
        if topic in topics.VIZ_TOPICS:  # a few a second, not one a step
            return lambda data: self.on_latest_time(topic, data)
        return lambda data: self.on_step_message(topic, data)

    def took(self) -> None:
        self.last_rx = time.monotonic()
        self.taken += 1

    def on_clock(self, data: bytes) -> None:
        self.took()
        self.clock_ns.append(cdr_stamp_ns(data))
        self.step_clock.set(self.clock_ns[-1])
        if self.record_clock:
            self.bag.write(topics.CLOCK, self.clock_ns[-1], data)
        self._write_pending(self.clock_ns)

    def on_desired(self, data: bytes) -> None:
        self.took()
        self.desired_ns.append(cdr_stamp_ns(data))
        if topics.DESIRED_JOINT_STATES in self.topics:
            self.bag.write(topics.DESIRED_JOINT_STATES, self.desired_ns[-1], data)
        self._write_pending(self.desired_ns)

    def _write_pending(self, base: list[int]) -> None:
        """Write what waited for the times of ``base`` that have now come."""
        for topic, queue in self.pending.items():
            while queue and self.base[topic] is base and self.step_counts[topic] < len(base):
                self._write_step(topic, queue.popleft())

    def on_stamped(self, topic: str, data: bytes) -> None:
        self.took()
        self.bag.write(topic, cdr_stamp_ns(data), data)

    def on_event(self, data: bytes) -> None:
        """A parameter event at the latest sim time received, as ``ros2 bag record
        --use-sim-time`` logs it: its own stamp is in the clock of whichever node sent it,
        and a node not on sim time (a tool, a probe) stamps wall time. /parameter_events
        is global: only the events of nodes in this recorder's namespace are its graph's."""
        self.took()
        try:
            node = cdr.parameter_event_node(data)
        except ValueError:
            node = ""  # not one to sort by namespace: recorded, as before
        if node and node.rpartition("/")[0] != self.get_namespace().rstrip("/"):
            return  # another graph's node (another namespace)
        self.bag.write(topics.PARAMETER_EVENTS, self.clock_ns[-1] if self.clock_ns else 0, data)

    def on_latest_time(self, topic: str, data: bytes) -> None:
        """A message logged at the latest sim time received (the viz node's scene)."""
        self.took()
        self.bag.write(topic, self.clock_ns[-1] if self.clock_ns else 0, data)

    def on_step_message(self, topic: str, data: bytes) -> None:
        self.took()
        base = self.time_base(topic)
        if self.step_counts[topic] < len(base) and not self.pending[topic]:
            self._write_step(topic, data)
        else:  # its step's time has not arrived yet
            self.pending[topic].append(data)

    def time_base(self, topic: str) -> list[int]:
        """The times the n-th message of ``topic`` takes the n-th of. The controller's
        topics: its desired states' stamps if a controller publishes them (decided at
        the first message, for both), else /clock's values (one answer per step)."""
        if topic in ANSWERED_WITH_DESIRED and not self.controller_timed:
            self.controller_timed = True
            if self.desired_ns or self.count_publishers(
                    topics.relative(topics.DESIRED_JOINT_STATES)):
                for answer in set(ANSWERED_WITH_DESIRED) & set(self.base):
                    self.base[answer] = self.desired_ns
        return self.base[topic]

    def _write_step(self, topic: str, data: bytes) -> None:
        self.bag.write(topic, self.base[topic][self.step_counts[topic]], data)
        self.step_counts[topic] += 1

    def request_stop(self) -> None:
        """Ask main()'s loop to drain and close; a second call cuts the drain short.

        Calls within SAME_STOP_S of the first are that same request: a terminal's
        Ctrl-C reaches every process of its group, and the launcher (run.sh)
        passes it on too, so one keypress often comes twice.
        """
        now = time.monotonic()
        if not self.stop_requested:
            self.stop_requested = True
            self.stop_requested_at = now
        elif now - self.stop_requested_at >= SAME_STOP_S:
            self.abort_drain = True

    def take_turn(self, executor: Executor) -> None:
        """One turn of main()'s loop: sleep take_period_s, then take every message that
        came meanwhile; with 0, wait for the next message (0.1 s at most)."""
        if self.take_period_s <= 0.0:
            executor.spin_once(timeout_sec=0.1)
            return
        time.sleep(self.take_period_s)
        # A turn ends once the executor has nothing more: two calls in a row that took no
        # message (the first may have run a timer or a service).
        idle = 0
        while idle < 2 and not self.stop_requested:
            before = self.taken
            executor.spin_once(timeout_sec=0.0)
            idle = 0 if self.taken != before else idle + 1

    def take_waiting(self) -> int:
        """Take, topic by topic, whatever the readers still hold; how many messages.

        An executor takes as many messages as the middleware announced to it (rclpy's
        events executor: the count each new-data callback brings); one the count missed
        would wait in the reader, acknowledged to its writer, until a later
        announcement, or be lost with the recorder at the end.
        """
        return sum(take_waiting(sub) for sub in list(self.subs))

    def quiet_needed(self) -> float:
        """How long a quiet spell ends the drain: short once the publishers are gone.

        A publisher that is still matched may yet resend what the recorder
        missed (reliable QoS repairs on its next heartbeat); one that left took
        its history along. /parameter_events is not counted: every node,
        this one too, publishes it for as long as it exists.
        """
        graph = [s for s in self.subs if self.graph_topic(s) in topics.GRAPH_TOPICS]
        if any(sub.get_publisher_count() for sub in graph):
            return max(self.drain_quiet_s, self.drain_linger_s)
        return self.drain_quiet_s

    def drain(self, executor: Executor | None = None) -> None:
        """Spin until no message came for drain_quiet_s and no graph publisher is
        matched any more, or none came for drain_linger_s; at most drain_timeout_s.

        Uses ``executor``, else the one the node is in, else a private one; call
        it from the thread that spins that executor.
        """
        own = None
        if executor is None:
            executor = self.executor
        if executor is None:
            executor = own = SingleThreadedExecutor(context=self.context)
            own.add_node(self)
        # The quiet time counts from the drain's start at the earliest: what
        # is in flight now may not have reached the wait set yet.
        self.last_rx = max(self.last_rx, time.monotonic())
        deadline = self.last_rx + self.drain_timeout_s
        try:
            while (
                self.context.ok()
                and not self.abort_drain
                and time.monotonic() - self.last_rx < self.quiet_needed()
                and time.monotonic() < deadline
            ):
                executor.spin_once(timeout_sec=self.drain_quiet_s / 10)
            if time.monotonic() >= deadline:
                self.get_logger().warning(
                    f"drain cut off after {self.drain_timeout_s} s: messages still came"
                )
            if self.context.ok():
                self.unannounced += self.take_waiting()
        finally:
            if own is not None:
                own.remove_node(self)
                own.shutdown()

    def close(self) -> None:
        """Close the bag (idempotent) with the verdict on it (metadata.yaml custom_data,
        integrity.judge: what it holds of what was published), and log both."""
        if not self.bag.is_open:
            return
        # Messages whose time never came (the run was cut): the latest time known.
        orphans = 0
        for topic, queue in self.pending.items():
            base = self.base[topic] or self.clock_ns
            while queue:
                self.bag.write(topic, base[-1] if base else 0, queue.popleft())
                orphans += 1
        verdict = self.verdict()
        for key, value in verdict.custom_data().items():
            self.bag.set_custom_data(key, value)
        self.bag.close()
        counts = ", ".join(f"{t} {n}" for t, n in self.bag.counts.items())
        total = sum(self.bag.counts.values())
        self.get_logger().info(f"closed {self.bag.path}: {total} messages ({counts})")
        if verdict.short():
            self.get_logger().error(
                f"the bag is incomplete, a failed run: topics short of what was published "
                f"({verdict.timing or 'timing unknown, judged as lockstep'}): "
                + ", ".join(f"{t} {n} of {verdict.published[t]}"
                            for t, n in verdict.short().items())
                + " (in lockstep every topic has one a step; in real time each of a node's "
                "topics as many as the others: a writer's messages were lost on the way)")
            self.check_ports()
            if self.replaced_ports:
                self.get_logger().warning(
                    "the likely cause: the shared-memory port "
                    + ", ".join(self.replaced_ports) + " made again under this recorder "
                    "(docs/faults.md)")
        if self.lost:
            self.get_logger().error(
                "the bag is incomplete, a failed run: messages the middleware reported lost, "
                "never recorded: " + ", ".join(f"{t} {n}" for t, n in self.lost.items()))
        if self.unannounced:
            self.get_logger().warning(
                f"{self.unannounced} messages were still in the readers after the drain, "
                "with no executor callback for them; taken and recorded")
        if orphans:
            self.get_logger().warning(f"{orphans} messages had no time of their step (no "
                                      "/clock, or no desired state for a controller's)")

    def graph_counts(self) -> dict[str, int]:
        """Messages of each graph topic in the bag; /clock's as taken, recorded or not."""
        counts = {t: n for t, n in self.bag.counts.items() if t in topics.GRAPH_TOPICS}
        counts[topics.CLOCK] = len(self.clock_ns)
        return counts

    def verdict(self) -> integrity.Verdict:
        """What the bag holds of what was published (integrity.judge), by the plant's
        timing (lockstep's rule if it never answered)."""
        return integrity.judge(self.graph_counts(), self.lost, self.timing)

    def short_topics(self) -> dict[str, int]:
        """The graph topics with messages, but more than SHORT_SLACK fewer than what was
        published (in lockstep the longest; a cut-off last step may lack that many)."""
        return self.verdict().short()

    def drain_and_close(self, executor: Executor | None = None) -> None:
        """Take what is still in flight, then close the bag."""
        if self.bag.is_open:
            self.drain(executor)
        self.close()


def main(args: list[str] | None = None, parameter_overrides: list[Parameter] | None = None) -> int:
    """Record until SIGINT/SIGTERM, then drain and close; 2 on a parameter refused at
    start (one it does not declare, a wrong type or value, a bag it may not replace)."""
    # rclpy's own signal handlers would shut the context down at once, and
    # nothing in flight could be drained: the recorder handles signals itself
    # (a flag, checked between callbacks, so no write is cut in half).
    if asks_for_help(sys.argv if args is None else args):  # no node started
        print(usage())
        return 0
    profile = middleware.choose_profile()  # as run_node does for the other nodes
    if not runtime_init("recorder", args):
        return EXIT_BAD_PARAMETER
    node = None
    previous = {}
    # Handlers before the node exists: a signal that comes as soon as the
    # subscriptions match must still end in a closed bag.
    early_stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        previous[signum] = signal.signal(
            signum, lambda *_: node.request_stop() if node else early_stop.append(True))
    status = 0
    try:
        try:
            node = Recorder(parameter_overrides=parameter_overrides or [])
        except (ValueError, FileExistsError, ParameterException) as err:
            # a refused parameter, as every node refuses one: one line, exit 2
            text = refusal(err) if isinstance(err, ParameterException) else err
            print(f"recorder: {text}", file=sys.stderr)
            status = EXIT_BAD_PARAMETER
            return status
        if early_stop:
            node.request_stop()
        node.get_logger().info(profile)
        realtime.apply("recorder", node.get_logger().info)
        executor = fast_executor()
        executor.add_node(node)
        ok = node.context.ok  # not rclpy.ok(): its default-context lookup, once a message
        while ok() and not node.stop_requested:
            node.take_turn(executor)
        node.drain_and_close(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if node is not None:
            node.close()
        teardown.exit_after(teardown.TEARDOWN_S, status)  # the bag is closed: see run_node
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
