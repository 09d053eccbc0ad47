"""Faults in the process graph: no recording is lost beyond what the recorder can promise.

A recorder killed with SIGKILL mid-run leaves a bag readable up to its last
flushed chunk, short of the run by at most flush_period_s (1 s) of sim time and what
came since its last take (take_period_s, 0.05 s), and
``uwarm repair`` makes the directory whole again; a controller killed mid-run
still leaves a bag that closes properly when the rest is stopped.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from graph_harness import assert_bag_is_reference
from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import graph_qos
from uw_arm_sim.harness.lockstep import Graph, reference, topic_counts

pytestmark = pytest.mark.process

BIN = Path(sys.prefix) / "bin"
# Long enough that the kill lands mid-run however late the test's /clock reader is matched
# (the graph runs 3,000 steps in 2-6 s); the run is interrupted, not finished.
STEPS = 20000
FLUSH_PERIOD_S = 1.0  # the recorder's default
TAKE_PERIOD_S = 0.05  # the recorder's default: what came since its last take is lost too
#: answers a SIGKILLed controller may have sent that never reach the recorder (see the test)
UNDELIVERED_TAIL = 5
#: s a process is held (SIGSTOP) mid-run: past the plant's default peer_timeout (2 s)
HOLD_S = 3.0


#: the plant's min_subscriptions with a ClockWatch(from_step_0=True) among its readers
WATCHED_MIN_SUBSCRIPTIONS = 3


class ClockWatch:
    """A reader of sim time in the test process: how far the plant has got (sim ns).

    By default it reads /clock, matched whenever discovery gets to it. ``from_step_0``:
    it reads the time from /joint_states and also reads /plant/hydro_points and
    /plant/actual_parameters, so that a plant started with ``min_subscriptions`` one
    above a Graph's (WATCHED_MIN_SUBSCRIPTIONS) takes step 0 only once this watch is
    matched, and the watch sees the whole run however fast the graph goes.
    """

    def __init__(self, context, from_step_0: bool = False) -> None:
        self.node = Node("clock_watch", context=context)
        self.latest_ns = -1
        if from_step_0:
            self.node.create_subscription(JointState, topics.JOINT_STATES, self._on_joints,
                                          graph_qos())
            for topic in (topics.HYDRO_POINTS, topics.ACTUAL_PARAMETERS):
                self.node.create_subscription(Float64MultiArray, topic, lambda data: None,
                                              graph_qos(), raw=True)
        else:
            self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, graph_qos())
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg: Clock) -> None:
        self.latest_ns = max(self.latest_ns, convert.ns_from_stamp(msg.clock))

    def _on_joints(self, msg: JointState) -> None:
        self.latest_ns = max(self.latest_ns, convert.ns_from_stamp(msg.header.stamp))

    def wait_for(self, sim_ns: int, graph: Graph, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while self.latest_ns < sim_ns:
            assert time.monotonic() < deadline, f"sim time stuck at {self.latest_ns} ns\n" \
                                                 f"{graph.logs_tail()}"
            for node, proc in graph.procs.items():
                assert proc.poll() is None, f"{node} exited\n{graph.logs_tail()}"
            self.executor.spin_once(timeout_sec=0.01)

    def wait_until_still(self, still_s: float, timeout: float) -> float:
        """Take /clock until it has not moved for ``still_s`` (what was in flight has
        come); the wall time that took, s. Fails if it is still moving at ``timeout``."""
        start = since = time.monotonic()
        seen = self.latest_ns
        while True:
            now = time.monotonic()
            if self.latest_ns != seen:
                seen, since = self.latest_ns, now
            elif now - since >= still_s:
                return now - start
            assert now - start < timeout, f"sim time still moving at {self.latest_ns} ns"
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        """Take /clock for ``seconds`` of wall time (a fault's length, not a wait)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def readable_prefix(mcap: Path) -> dict[str, list[int]]:
    """Log times per channel id of every message a plain stream read gets before the cut."""
    times: dict[str, list[int]] = {}
    with mcap.open("rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Message):
                    times.setdefault(str(record.channel_id), []).append(record.log_time)
        except (McapError, EOFError, ValueError):  # the cut-off tail
            pass
    return times


def test_sigkilled_recorder_loses_at_most_a_second_and_repair_makes_the_bag_whole(
        tmp_path, ros_env, context):
    bag = tmp_path / "run"
    watch = ClockWatch(context)
    graph = Graph(bag, "adaptive_robust", ros_env, STEPS, plant_params=["ack_timeout:=0.5"])
    try:
        graph.start()
        # Past one sim-time flush period (and so past at least one chunk).
        watch.wait_for(int(1.3e9), graph)
        graph.procs["recorder"].send_signal(signal.SIGKILL)
        killed_at_ns = watch.latest_ns
        assert graph.procs["recorder"].wait(timeout=30) == -signal.SIGKILL
    finally:
        watch.close()
        # The others' publishers still wait for acks from the dead recorder until
        # its lease runs out (a shutdown matter, not this test's): no long grace.
        graph.stop(grace=3.0)
    (mcap,) = bag.glob("*.mcap")
    assert not (bag / "metadata.yaml").exists()

    # Readable as it is, up to the last chunk that reached the file.
    stream_times = readable_prefix(mcap)
    assert stream_times, "no chunk reached the file"
    last_ns = max(max(t) for t in stream_times.values())
    lost_s = (killed_at_ns - last_ns) / 1e9
    # The chunk not yet flushed (under flush_period_s of sim time) and what came since the
    # last take (take_period_s of wall time; the graph runs at most 2x real time here).
    assert lost_s <= FLUSH_PERIOD_S + 2 * TAKE_PERIOD_S, f"lost {lost_s:.3f} s of sim time"

    repaired = subprocess.run([BIN / "uwarm", "repair", str(bag)], capture_output=True,
                              text=True, timeout=300)
    assert repaired.returncode == 0, repaired.stdout + repaired.stderr
    assert repaired.stdout.startswith(f"repaired {bag}")
    doctor = subprocess.run([BIN / "pymcap-cli", "doctor", str(mcap)], capture_output=True,
                            text=True, timeout=120)
    assert doctor.returncode == 0, doctor.stdout + doctor.stderr
    with Reader(bag) as reader:  # the directory opens as a rosbag2 bag again
        assert reader.message_count == sum(len(t) for t in stream_times.values())
        assert reader.end_time - 1 == last_ns
    # What came back is the run itself: every topic a gapless prefix of the reference.
    counts = topic_counts(bag)
    assert min(counts.values()) > 0.3 * (last_ns / 1e6), counts
    assert max(counts.values()) - min(counts.values()) <= 2, counts
    clock = np.array([t for t, _ in bagio.read_bag(bag)[topics.CLOCK]])
    np.testing.assert_array_equal(clock, np.arange(len(clock)) * 1_000_000)
    assert_bag_is_reference(bag, reference("adaptive_robust", STEPS),
                            steps=min(counts.values()) - 1)


def test_sigkilled_controller_still_leaves_a_closed_bag(tmp_path, ros_env, context):
    bag = tmp_path / "run"
    watch = ClockWatch(context)
    graph = Graph(bag, "adaptive_robust", ros_env, STEPS, plant_params=["ack_timeout:=0.5"])
    try:
        graph.start()
        watch.wait_for(int(0.3e9), graph)
        seen_step = watch.latest_ns // 1_000_000  # the plant had every command before it
        graph.procs["controller"].send_signal(signal.SIGKILL)
        for node in ("plant", "ocean", "recorder"):
            graph.signal(node, signal.SIGINT)
        status = {node: graph.procs[node].wait(timeout=60)
                  for node in ("plant", "ocean", "recorder")}
    finally:
        watch.close()
        graph.stop()
    assert status["recorder"] == 0, graph.logs_tail()
    (mcap,) = bag.glob("*.mcap")
    doctor = subprocess.run([BIN / "pymcap-cli", "doctor", str(mcap)], capture_output=True,
                            text=True, timeout=120)
    assert doctor.returncode == 0, doctor.stdout + doctor.stderr
    counts = topic_counts(bag)
    # The plant lives on to its SIGINT and waits for its readers' acknowledgements, so
    # the bag has every state it sent up to the one the watch saw.
    assert counts[topics.CLOCK] >= seen_step + 1, counts
    # The dead controller had sent seen_step commands, but what it had sent and the
    # recorder had not yet received when it died is lost: nobody resends it. Its writer
    # sends to one reader after another, so the plant can have a command the recorder
    # never gets (seen in CI: 299 of 300), and a sample lost on the way would have been
    # asked for again only at the next heartbeat (0.1 s). A few steps' margin for that tail.
    commands = counts[topics.EFFORT_COMMANDS]
    assert commands >= seen_step - UNDELIVERED_TAIL, (seen_step, counts)
    # Up to the last step with every answer recorded (the ocean is stopped at the
    # same moment, so it may have answered one step fewer; the kill may fall between
    # the controller's command and its estimates) the run is the reference's.
    answered = min(counts[t] for t in (topics.EFFORT_COMMANDS, topics.ESTIMATES,
                                       topics.DESIRED_JOINT_STATES, topics.OCEAN_CURRENT,
                                       topics.OCEAN_WAVE_VELOCITY))
    assert answered >= commands - 1, counts
    assert_bag_is_reference(bag, reference("adaptive_robust", STEPS), steps=answered - 1)


def test_a_peer_held_for_seconds_costs_time_not_the_result(tmp_path, ros_env, context):
    """The controller held (SIGSTOP) for HOLD_S mid-run, past the plant's default
    peer_timeout (2 s): lockstep waits (a Graph's plant waits 30 s), and the bag is still
    the reference's. With the default the run turns into a fault run (the safe action),
    which is why every Graph takes the longer timeout.

    The run must finish for its bag to be compared whole, so it is short (3,000 steps,
    about 2 s on a quick day): the watch is matched before step 0, or the run could end
    before a late /clock reader saw 0.3 s (it did once)."""
    steps = 3000
    watch = ClockWatch(context, from_step_0=True)
    graph = Graph(tmp_path / "run", "adaptive_robust", ros_env, steps,
                  plant_params=[f"min_subscriptions:={WATCHED_MIN_SUBSCRIPTIONS}"])
    try:
        graph.start()
        watch.wait_for(int(0.3e9), graph)
        graph.signal("controller", signal.SIGSTOP)
        settled_s = watch.wait_until_still(0.3, timeout=HOLD_S - 1.0)
        held_ns = watch.latest_ns
        watch.spin_for(HOLD_S - settled_s)
        advanced_ns = watch.latest_ns - held_ns
        graph.signal("controller", signal.SIGCONT)
        status = graph.finish()
    finally:
        graph.signal("controller", signal.SIGCONT)
        watch.close()
        graph.stop()
    assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail()
    assert "applying" not in graph.log("plant"), graph.logs_tail()  # no safe action
    assert advanced_ns == 0, advanced_ns  # the plant waited: sim time stood still
    assert topic_counts(graph.bag) == dict.fromkeys(topics.GRAPH_TOPICS, steps + 1), \
        graph.logs_tail()
    assert_bag_is_reference(graph.bag, reference("adaptive_robust", steps))


def test_recorder_waits_for_repairs_while_publishers_remain(tmp_path, context):
    """Quiet ends the drain at once only when the publishers are gone (they may yet resend)."""
    from rclpy.parameter import Parameter

    from uw_arm_sim.bag.recorder import Recorder

    recorder = Recorder(context=context, parameter_overrides=[
        Parameter("bag_path", value=str(tmp_path / "bag")),
        Parameter("drain_quiet_s", value=0.2), Parameter("drain_linger_s", value=2.0)])
    source = Node("source", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(source)
    try:
        assert recorder.quiet_needed() == 0.2
        # The recorder takes the plant's topics once the plant's peers are there.
        peers = [source.create_publisher(Float64MultiArray, t, graph_qos()) for t in
                 (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY)]
        pub = source.create_publisher(Clock, topics.CLOCK, graph_qos())
        deadline = time.monotonic() + 20
        while recorder.quiet_needed() != 2.0:
            assert time.monotonic() < deadline, "publisher never matched"
            executor.spin_once(timeout_sec=0.05)
        for p in (pub, *peers):
            source.destroy_publisher(p)
        while recorder.quiet_needed() != 0.2:
            assert time.monotonic() < deadline, "publisher never unmatched"
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        recorder.close()
        recorder.destroy_node()
        source.destroy_node()


def test_recorder_stopped_right_after_a_burst_loses_nothing(tmp_path, ros_env, context):
    """A burst overruns the recorder's sockets; the drain waits for DDS to resend what was lost."""
    bag = tmp_path / "bag"
    steps = 4000
    recorder = subprocess.Popen(
        [Path(sys.prefix) / "lib" / "uw_arm" / "recorder", "--ros-args", "-p",
         f"recorder:bag_path:={bag}"], env=ros_env)
    source = Node("burst", context=context)
    try:
        pubs = {t: source.create_publisher(Float64MultiArray if "Float64" in ty else
                                           JointState if "JointState" in ty else Clock,
                                           t, graph_qos())
                for t, ty in topics.GRAPH_TOPICS.items()}
        deadline = time.monotonic() + 30
        while min(p.get_subscription_count() for p in pubs.values()) < 1:
            assert time.monotonic() < deadline, "recorder never matched"
            time.sleep(0.01)
        points = convert.multiarray_from_points(np.zeros((2, 3)), Float64MultiArray)
        for k in range(steps):  # as fast as this process can: ~40,000 messages/s
            stamp = convert.stamp_from_ns(k * 1_000_000, Time)
            joints = JointState(name=list(topics.JOINT_NAMES), position=[0.0, 0.0])
            joints.header.stamp = stamp
            for topic, pub in pubs.items():
                pub.publish(Clock(clock=stamp) if topic == topics.CLOCK else
                            joints if "JointState" in topics.GRAPH_TOPICS[topic] else points)
        recorder.send_signal(signal.SIGINT)  # at once, the publishers still there
        assert recorder.wait(timeout=60) == 0
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait()
        source.destroy_node()
    assert topic_counts(bag) == dict.fromkeys(topics.GRAPH_TOPICS, steps)
