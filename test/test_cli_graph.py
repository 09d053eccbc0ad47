"""uwarm topics / echo / play against other processes on the test's ROS domain."""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import graph_qos

pytestmark = pytest.mark.process

UWARM = [sys.executable, "-m", "uw_arm_sim.cli"]
DT_NS = 20_000_000  # 20 ms steps: a 1 s bag of 51 steps
STEPS = 50

# A process that publishes one /controller/estimates message (reliable, transient local,
# depth 1: a latched publisher), says "ready" and stays until SIGINT/SIGTERM.
PUBLISHER = """
import rclpy, rclpy.signals
from std_msgs.msg import Float64MultiArray
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import latched_qos
from uw_arm_sim.graph.runtime import install_sigterm
rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
install_sigterm()
node = rclpy.create_node("estimates_source")
pub = node.create_publisher(Float64MultiArray, topics.ESTIMATES, latched_qos())
pub.publish(convert.multiarray_from_vector([2.5, 0.25, 0.5, 0.0, 1e-05],
                                           convert.ESTIMATES_LABEL, Float64MultiArray))
print("ready", flush=True)
try:
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)
except KeyboardInterrupt:
    pass
"""
ESTIMATES_YAML = """\
layout:
  dim:
  - label: a1,a2,a3,b1,b2
    size: 5
    stride: 5
  data_offset: 0
data:
- 2.5
- 0.25
- 0.5
- 0.0
- 1.0e-05
---
"""


def uwarm(args: list, env: dict[str, str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([*UWARM, *map(str, args)], env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture
def publisher(ros_env):
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER], env=ros_env,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline() == "ready\n"
    yield proc
    proc.terminate()
    proc.wait(timeout=30)


def test_topics_lists_names_and_types_of_another_process(publisher, ros_env):
    line = f"{topics.ESTIMATES} [std_msgs/msg/Float64MultiArray]"
    deadline = time.monotonic() + 30.0
    while True:  # discovery has no end signal: ask again until it has seen the publisher
        out = uwarm(["topics", "--wait", "5"], ros_env)
        assert out.returncode == 0, out.stderr
        lines = out.stdout.splitlines()
        if line in lines or time.monotonic() > deadline:
            break
    assert line in lines
    assert lines == sorted(lines)
    names = uwarm(["topics", "--no-types", "--wait", "5"], ros_env).stdout.splitlines()
    assert topics.ESTIMATES in names and all(" " not in n for n in names)


def test_topics_lists_a_live_graph_the_same_way_on_every_call(tmp_path, ros_env):
    from uw_arm_sim.harness.lockstep import Graph

    wanted = [f"{t} [{m}]" for t, m in sorted({**topics.GRAPH_TOPICS,
                                                **topics.LATCHED_TOPICS}.items())]
    with Graph(tmp_path / "bag", "adaptive_robust", ros_env, steps=10_000_000) as graph:
        graph.wait_for_log("plant", "peers matched")
        listings = []
        for _ in range(3):
            out = uwarm(["topics"], ros_env)  # the default --spin-time
            assert out.returncode == 0, out.stderr
            listings.append(out.stdout.splitlines())
    differ = [sorted(set(listing) ^ set(listings[0])) for listing in listings]
    assert differ == [[]] * len(listings), differ
    assert [line for line in listings[0] if line in wanted] == wanted, listings[0]


def test_topics_refuses_a_bad_spin_time(ros_env):
    out = uwarm(["topics", "--spin-time", "-1"], ros_env)
    assert out.returncode != 0 and "--spin-time" in out.stderr, out.stderr


def test_echo_once_prints_the_transient_local_history_as_ros2_yaml(publisher, ros_env):
    # The message was published before echo started: only a reader that adapted to
    # the transient-local publisher gets it.
    out = uwarm(["echo", topics.ESTIMATES, "--once", "--wait", "20"], ros_env)
    assert out.returncode == 0, out.stderr
    assert out.stdout == ESTIMATES_YAML
    assert yaml.safe_load(out.stdout.removesuffix("---\n"))["data"][0] == 2.5


def test_echo_csv_prints_one_line_of_fields(publisher, ros_env):
    out = uwarm(["echo", topics.ESTIMATES, "--once", "--csv", "--wait", "20"], ros_env)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "a1,a2,a3,b1,b2,5,5,0,2.5,0.25,0.5,0.0,1e-05\n"


def test_echo_with_a_volatile_reader_gets_no_history(publisher, ros_env):
    # An explicit volatile reader is compatible with the publisher but, as DDS has
    # it, gets only what is published after it matched: here nothing.
    out = uwarm(["echo", topics.ESTIMATES, "--qos-durability", "volatile",
                 "--qos-reliability", "reliable", "--timeout", "2", "--wait", "20"], ros_env)
    assert out.returncode == 0, out.stderr
    assert out.stdout == ""


def test_echo_of_a_missing_topic_is_a_clear_error(ros_env):
    out = uwarm(["echo", "/no/such/topic", "--wait", "0.5"], ros_env)
    assert out.returncode == 1
    assert "uwarm echo: error: topic /no/such/topic not found on the graph within 0.5 s" \
        in out.stderr
    assert "Traceback" not in out.stderr
    out = uwarm(["echo", "bad name"], ros_env)
    assert out.returncode == 1 and "invalid topic name 'bad name'" in out.stderr


def write_bag(path: Path) -> Path:
    """/clock, /joint_states and /arm/effort_commands for k = 0..STEPS, t_k = k DT_NS."""
    T = bagio.TYPESTORE.types
    with bagio.BagWriter(path) as bag:
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.EFFORT_COMMANDS):
            bag.add_topic(topic, topics.GRAPH_TOPICS[topic])
        for k in range(STEPS + 1):
            t_ns = k * DT_NS
            stamp = convert.stamp_from_ns(t_ns, T["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, t_ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            joints = T["sensor_msgs/msg/JointState"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
                name=list(topics.JOINT_NAMES), position=np.array([k, -k], float),
                velocity=np.array([0.5 * k, 1.0]), effort=np.zeros(2))
            bag.write_message(topics.JOINT_STATES, t_ns, joints)
            bag.write_message(topics.EFFORT_COMMANDS, t_ns, convert.multiarray_from_vector(
                [k, -2.0 * k], convert.EFFORT_LABEL, T["std_msgs/msg/Float64MultiArray"]))
    return path


@pytest.fixture
def bag(tmp_path) -> Path:
    return write_bag(tmp_path / "bag")


TYPES = {topics.CLOCK: Clock, topics.JOINT_STATES: JointState,
         topics.EFFORT_COMMANDS: Float64MultiArray}


class Probe:
    """Raw subscriptions to the bag's topics; each message with its receipt time."""

    def __init__(self, context, subscribe: tuple[str, ...] = tuple(TYPES)) -> None:
        self.node = Node("probe", context=context)
        self.got: dict[str, list[tuple[float, bytes]]] = {t: [] for t in TYPES}
        for topic in subscribe:
            self.node.create_subscription(
                TYPES[topic], topic,
                lambda raw, topic=topic: self.got[topic].append((time.monotonic(), raw)),
                graph_qos(), raw=True)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], deadline_s: float,
                   each: Callable[[], None] = lambda: None) -> None:
        deadline = time.monotonic() + deadline_s
        while not done():
            assert time.monotonic() < deadline, "condition not met before the deadline"
            self.executor.spin_once(timeout_sec=0.01)
            each()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def play(bag: Path, probe: Probe, env: dict[str, str], *args: str,
         expect: dict[str, int], each: Callable[[], None] = lambda: None) -> None:
    """Run uwarm play to the end while the probe takes the expected message counts."""
    proc = subprocess.Popen([*UWARM, "play", str(bag), "--wait-for-subscribers", "30", *args],
                            env=env, stderr=subprocess.PIPE, text=True)
    try:
        probe.spin_until(
            lambda: proc.poll() is not None
            and all(len(probe.got[t]) >= n for t, n in expect.items()), 60.0, each)
        assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    assert {t: len(probe.got[t]) for t in expect} == expect


def bag_raw(bag: Path) -> dict[str, list[bytes]]:
    with Reader(bag) as reader:
        out: dict[str, list[bytes]] = {c.topic: [] for c in reader.connections}
        for conn, _, raw in reader.messages():
            out[conn.topic].append(bytes(raw))
    return out


def test_play_republishes_every_message_in_order_bit_for_bit(bag, context, ros_env):
    probe = Probe(context)
    play(bag, probe, ros_env, expect=dict.fromkeys(TYPES, STEPS + 1))
    recorded = bag_raw(bag)
    for topic in TYPES:
        assert [raw for _, raw in probe.got[topic]] == recorded[topic], topic
    probe.close()


def clock_ns(raw: bytes) -> int:
    return bagio.cdr_stamp_ns(raw)


def test_play_with_clock_publishes_one_monotonic_clock_per_step(bag, context, ros_env):
    probe = Probe(context)
    play(bag, probe, ros_env, "--clock", expect=dict.fromkeys(TYPES, STEPS + 1))
    # The player's /clock replaced the recorded one: one per step, not two.
    values = [clock_ns(raw) for _, raw in probe.got[topics.CLOCK]]
    assert values == [k * DT_NS for k in range(STEPS + 1)]
    assert np.all(np.diff(values) > 0)
    probe.close()


def wall_span(probe: Probe, topic: str) -> float:
    """Wall time from step STEPS // 5 to the last, as the median interval between the
    receipts of successive steps times their count: a stall of the host and the player's
    catch-up after it (its schedule is kept from its start) move a few intervals, not
    the median."""
    times = [t for t, _ in probe.got[topic]][STEPS // 5:]
    return statistics.median(np.diff(times)) * (len(times) - 1)


def test_play_keeps_the_recorded_timing_and_rate_2_halves_it(bag, context, ros_env):
    # Timing from the receipts of a late part of the run (steps 10..50, 0.8 s of
    # bag time), so the first match's delivery latency does not count.
    bag_span = (STEPS - STEPS // 5) * DT_NS / 1e9
    spans = {}
    for rate in (1.0, 2.0):
        probe = Probe(context)
        play(bag, probe, ros_env, "--rate", str(rate), "--clock",
             expect=dict.fromkeys(TYPES, STEPS + 1))
        spans[rate] = wall_span(probe, topics.CLOCK)
        # Every message of a step came no earlier than its schedule allows.
        for topic in TYPES:
            received = [t for t, _ in probe.got[topic]]
            assert received == sorted(received)
        probe.close()
    assert spans[1.0] == pytest.approx(bag_span, abs=0.15)
    assert spans[2.0] == pytest.approx(bag_span / 2, abs=0.15)
    assert 1.5 < spans[1.0] / spans[2.0] < 2.5


def test_play_topics_publishes_only_those(bag, context, ros_env):
    probe = Probe(context)
    foreign = []

    def check_publishers() -> None:
        for topic in (topics.CLOCK, topics.EFFORT_COMMANDS):
            foreign.extend(i.node_name for i in probe.node.get_publishers_info_by_topic(topic))

    play(bag, probe, ros_env, "--topics", topics.JOINT_STATES,
         expect={topics.JOINT_STATES: STEPS + 1, topics.CLOCK: 0, topics.EFFORT_COMMANDS: 0},
         each=check_publishers)
    assert foreign == []
    assert [raw for _, raw in probe.got[topics.JOINT_STATES]] == bag_raw(bag)[topics.JOINT_STATES]
    probe.close()


@pytest.mark.parametrize("args, code, message", [
    (["play", "{tmp}/missing"], 1, "uwarm play: error: bag {tmp}/missing does not exist"),
    (["play", "{bag}", "--topics", "/nope"], 1, "topic(s) /nope not in bag {bag}; it has"),
    (["play", "{bag}", "--rate", "0"], 1, "--rate must be a number > 0, got 0.0"),
    (["play", "{bag}", "--rate", "fast"], 2, "argument --rate/-r: invalid float value"),
    (["play"], 2, "the following arguments are required: bag"),
    (["play", "{tmp}"], 1, "uwarm play: error:"),
])
def test_play_bad_input_is_a_clear_error(bag, tmp_path, ros_env, args, code, message):
    fill = {"tmp": tmp_path, "bag": bag}
    out = uwarm([a.format(**fill) for a in args], ros_env)
    assert out.returncode == code
    assert message.format(**fill) in out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("verb", ["topics", "echo", "play"])
def test_each_verb_has_help(verb, ros_env):
    out = uwarm([verb, "--help"], ros_env)
    assert out.returncode == 0
    assert out.stdout.startswith(f"usage: uwarm {verb}")


def test_the_graph_tools_take_a_namespace(launch, ros_env, tmp_path):
    """echo and topics read a graph under /left, play replays a bag into /right, and
    record's node runs under its namespace (as every verb's: -r __ns:=/NS)."""
    from uw_arm_sim import cli

    launch("plant", "-r", "__ns:=/left")  # offers /left/robot_description, latched
    out = uwarm(["echo", "--namespace", "left", topics.ROBOT_DESCRIPTION, "--once", "-f",
                 "--wait", "30"], ros_env)
    assert out.returncode == 0 and "<robot" in out.stdout, out.stderr
    listed = uwarm(["topics", "--namespace", "left", "--no-types"], ros_env).stdout.split()
    assert f"/left{topics.JOINT_STATES}" in listed, listed
    assert all(name.startswith("/left/") or name in cli.GLOBAL for name in listed), listed

    bag = tmp_path / "bag"
    t = bagio.TYPESTORE.types
    with bagio.BagWriter(bag) as writer:
        writer.add_topic(topics.ROBOT_DESCRIPTION, topics.LATCHED_TOPICS[topics.ROBOT_DESCRIPTION])
        writer.write_message(topics.ROBOT_DESCRIPTION, 0, t["std_msgs/msg/String"](data="<arm/>"))
    player = subprocess.Popen([*UWARM, "play", "--namespace", "right", str(bag)], env=ros_env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        out = uwarm(["echo", "--namespace", "/right", topics.ROBOT_DESCRIPTION, "--once",
                     "--wait", "30"], ros_env)
        assert out.returncode == 0 and "<arm/>" in out.stdout, out.stderr
        assert player.wait(timeout=60) == 0, player.stderr.read() if player.stderr else ""
    finally:
        player.kill()
    args = cli.build_parser().parse_args(["record", "--namespace", "left", "-o", "x"])
    assert cli.ros_args_of(args) == ["-r", "__ns:=/left"]
    bad = uwarm(["record", "--namespace", "9lives", "-o", tmp_path / "never"], ros_env)
    assert bad.returncode == 1 and "--namespace '9lives' is not a ROS namespace" in bad.stderr
