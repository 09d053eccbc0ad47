"""Faults in the process graph: no recording is lost beyond what the recorder can promise.

A recorder killed with SIGKILL mid-run leaves a bag readable up to its last
flushed chunk, short of the run by at most flush_period_s (1 s) of sim time, and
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
from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from test_domains import Graph, assert_bag_is_reference, reference, topic_counts

from uw_arm_sim import bagio, convert, topics
from uw_arm_sim.qos import graph_qos

pytestmark = pytest.mark.integration

BIN = Path(sys.prefix) / "bin"
STEPS = 3000
FLUSH_PERIOD_S = 1.0  # the recorder's default


class ClockWatch:
    """A /clock reader in the test process: how far the plant has got (sim ns)."""

    def __init__(self, context) -> None:
        self.node = Node("clock_watch", context=context)
        self.latest_ns = -1
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, graph_qos())
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg: Clock) -> None:
        self.latest_ns = max(self.latest_ns, convert.ns_from_stamp(msg.clock))

    def wait_for(self, sim_ns: int, graph: Graph, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while self.latest_ns < sim_ns:
            assert time.monotonic() < deadline, f"sim time stuck at {self.latest_ns} ns\n" \
                                                 f"{graph.logs_tail()}"
            for node, proc in graph.procs.items():
                assert proc.poll() is None, f"{node} exited\n{graph.logs_tail()}"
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
    assert lost_s <= FLUSH_PERIOD_S, f"lost {lost_s:.3f} s of sim time"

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
        graph.procs["controller"].send_signal(signal.SIGKILL)
        for node in ("plant", "ocean", "recorder"):
            graph.procs[node].send_signal(signal.SIGINT)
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
    commands = counts[topics.EFFORT_COMMANDS]
    assert commands >= 300, counts
    # Up to the controller's last recorded command the run is the reference's.
    assert_bag_is_reference(bag, reference("adaptive_robust", STEPS), steps=commands - 1)
