"""uwarm play's schedule and bag selection, and echo's text and QoS rules (no DDS)."""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rosbags.interfaces import QosDurability, QosReliability
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.bag.playback import BagPlayback, offered_qos, play
from uw_arm_sim.bag.player import qos_profile
from uw_arm_sim.graph import convert, msg_text, topics
from uw_arm_sim.graph.introspect import choose_qos, full_topic_name

T = bagio.TYPESTORE.types


def write_bag(path: Path, steps: int = 4, dt_ns: int = 10_000_000) -> Path:
    """/clock, /joint_states and /arm/effort_commands for k = 0..steps, t_k = k dt."""
    with bagio.BagWriter(path) as bag:
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.EFFORT_COMMANDS):
            bag.add_topic(topic, topics.GRAPH_TOPICS[topic])
        for k in range(steps + 1):
            stamp = convert.stamp_from_ns(k * dt_ns, T["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, k * dt_ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
            joints = T["sensor_msgs/msg/JointState"](
                header=header, name=list(topics.JOINT_NAMES), position=np.array([k, -k], float),
                velocity=np.zeros(2), effort=np.zeros(2))
            bag.write_message(topics.JOINT_STATES, k * dt_ns, joints)
            bag.write_message(topics.EFFORT_COMMANDS, k * dt_ns, convert.multiarray_from_vector(
                [k, 2.0 * k], convert.EFFORT_LABEL, T["std_msgs/msg/Float64MultiArray"]))
    return path


class FakeClock:
    """now() and sleep() of a clock that moves only when slept on."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0.0
        self.t += s


def messages(times_ns: list[int]) -> list[tuple[str, int, bytes]]:
    return [(f"/t{i}", t, bytes([i])) for i, t in enumerate(times_ns)]


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_play_publishes_each_message_at_its_log_time_over_rate(rate):
    clock, sent = FakeClock(), []
    times = [5_000_000_000, 5_000_000_000, 5_010_000_000, 5_250_000_000]
    count = play(messages(times), 5_000_000_000, rate,
                 lambda topic, raw: sent.append((topic, raw, clock.t)),
                 now=clock.now, sleep=clock.sleep)
    assert count == 4
    assert [(topic, raw) for topic, raw, _ in sent] == [(t, r) for t, _, r in messages(times)]
    expected = [100.0 + (t - times[0]) / 1e9 / rate for t in times]
    np.testing.assert_allclose([at for *_, at in sent], expected, rtol=0, atol=1e-9)


def test_play_sends_clock_once_per_log_time_before_its_messages():
    clock, events = FakeClock(), []
    times = [0, 0, 1_000_000, 1_000_000, 1_000_000, 3_000_000]
    play(messages(times), 0, 1.0, lambda topic, raw: events.append(topic),
         lambda t_ns: events.append(t_ns), now=clock.now, sleep=clock.sleep)
    assert events == [0, "/t0", "/t1", 1_000_000, "/t2", "/t3", "/t4", 3_000_000, "/t5"]


def test_play_does_not_wait_for_messages_already_due():
    # A publisher that fell behind catches up without sleeping (no drift added).
    clock = FakeClock()

    def slow_publish(topic: str, raw: bytes) -> None:
        clock.t += 0.05  # each publish takes 50 ms, the messages are 10 ms apart

    slept = []
    play(messages([0, 10_000_000, 20_000_000, 200_000_000]), 0, 1.0, slow_publish,
         now=clock.now, sleep=lambda s: (slept.append(s), clock.sleep(s)))
    assert slept == [pytest.approx(0.2 - 0.15, abs=1e-9)]


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan")])
def test_play_rejects_a_rate_that_is_not_positive(rate):
    with pytest.raises(ValueError, match="rate must be > 0"):
        play([], 0, rate, lambda topic, raw: None)


def test_bag_playback_selects_topics_in_log_time_order(tmp_path):
    bag = write_bag(tmp_path / "bag")
    with BagPlayback(bag) as playback:
        assert set(playback.topics) == {topics.CLOCK, topics.JOINT_STATES, topics.EFFORT_COMMANDS}
        assert playback.message_count == 15
        assert playback.start_ns == 0
        log_times = [t for _, t, _ in playback.messages()]
        assert log_times == sorted(log_times) and len(log_times) == 15
    with BagPlayback(bag, [topics.EFFORT_COMMANDS]) as playback:
        got = list(playback.messages())
        assert {topic for topic, _, _ in got} == {topics.EFFORT_COMMANDS}
        assert [t for _, t, _ in got] == [k * 10_000_000 for k in range(5)]
        raw = got[2][2]
        msg = bagio.TYPESTORE.deserialize_cdr(raw, topics.GRAPH_TOPICS[topics.EFFORT_COMMANDS])
        np.testing.assert_array_equal(convert.vector_from_multiarray(msg), [2.0, 4.0])


def test_bag_playback_with_clock_keeps_the_recorded_clock_as_time_marks_only(tmp_path):
    bag = write_bag(tmp_path / "bag")
    with BagPlayback(bag, clock=True) as playback:
        assert topics.CLOCK not in playback.topics  # no publisher for it
        assert playback.message_count == 10
        assert {raw for topic, _, raw in playback.messages() if topic == topics.CLOCK} == {None}
        assert playback.clock_qos == bagio.contract_qos()
    with BagPlayback(bag, [topics.CLOCK], clock=True) as playback:
        assert playback.topics == {}
        clock, ticks, sent = FakeClock(), [], []
        count = play(playback.messages(), playback.start_ns, 1.0,
                     lambda topic, raw: sent.append(topic), ticks.append,
                     now=clock.now, sleep=clock.sleep)
        # The player's own /clock, once per recorded step; nothing else.
        assert (count, sent, ticks) == (0, [], [k * 10_000_000 for k in range(5)])


def test_bag_playback_offers_the_recorded_qos(tmp_path):
    with BagPlayback(write_bag(tmp_path / "bag")) as playback:
        for topic in playback.topics.values():
            assert topic.qos == bagio.contract_qos()
            profile = qos_profile(topic.qos)
            assert profile.reliability == ReliabilityPolicy.RELIABLE
            assert profile.durability == DurabilityPolicy.VOLATILE  # as the graph offers
            assert profile.history == HistoryPolicy.KEEP_LAST
            assert profile.depth == topics.QOS_DEPTH


def test_offered_qos_falls_back_as_rosbag2_does_for_mixed_publishers():
    reliable = bagio.contract_qos()
    best_effort = reliable._replace(reliability=QosReliability.BEST_EFFORT,
                                    durability=QosDurability.VOLATILE)
    assert offered_qos([reliable, reliable]) == reliable
    mixed = offered_qos([reliable, best_effort])
    assert mixed.reliability == QosReliability.BEST_EFFORT
    assert mixed.durability == QosDurability.VOLATILE
    assert offered_qos([]) == reliable


def test_bag_playback_names_what_is_wrong(tmp_path):
    with pytest.raises(FileNotFoundError, match="bag .*missing does not exist"):
        BagPlayback(tmp_path / "missing")
    bag = write_bag(tmp_path / "bag")
    with pytest.raises(ValueError, match=r"/nope not in bag .*it has /arm/effort_commands"):
        BagPlayback(bag, [topics.CLOCK, "/nope"])


def estimates_msg() -> Float64MultiArray:
    return convert.multiarray_from_vector([2.189, 0.267, 0.5, 0.0, -1e-05],
                                          convert.ESTIMATES_LABEL, Float64MultiArray)


# What `ros2 topic echo` prints for these messages (rosidl_runtime_py, Jazzy).
ESTIMATES_YAML = """\
layout:
  dim:
  - label: a1,a2,a3,b1,b2
    size: 5
    stride: 5
  data_offset: 0
data:
- 2.189
- 0.267
- 0.5
- 0.0
- -1.0e-05
"""
JOINTS_YAML = """\
header:
  stamp:
    sec: 1
    nanosec: 500000000
  frame_id: ''
name:
- joint1
- joint2
position:
- 0.25
- -0.5
velocity:
- 1.0
- 2.0
effort: []
"""


def joints_msg() -> JointState:
    msg = JointState(name=list(topics.JOINT_NAMES), position=[0.25, -0.5], velocity=[1.0, 2.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, 500_000_000
    return msg


@pytest.mark.parametrize("to_yaml", [msg_text.message_to_yaml, msg_text.to_yaml])
def test_yaml_is_what_ros2_topic_echo_prints(to_yaml):
    assert to_yaml(estimates_msg()) == ESTIMATES_YAML
    assert to_yaml(joints_msg()) == JOINTS_YAML


@pytest.mark.parametrize("to_csv", [msg_text.message_to_csv, msg_text.to_csv])
def test_csv_is_what_ros2_topic_echo_csv_prints(to_csv):
    assert to_csv(estimates_msg()) == "a1,a2,a3,b1,b2,5,5,0,2.189,0.267,0.5,0.0,-1e-05"
    assert to_csv(joints_msg()) == "1,500000000,,joint1,joint2,0.25,-0.5,1.0,2.0,"


def test_long_arrays_and_strings_are_cut_like_ros2():
    msg = convert.multiarray_from_vector(np.arange(4.0), "a,b,c,d", Float64MultiArray)
    text = msg_text.message_to_yaml(msg, truncate_length=2)
    assert "  - label: a,...\n" in text
    assert text.endswith("data:\n- 0.0\n- 1.0\n- '...'\n")
    assert msg_text.message_to_csv(msg, truncate_length=2) == "a,...,4,4,0,0.0,1.0,..."
    tree = msg_text.message_to_ordereddict(msg)
    assert isinstance(tree, OrderedDict) and list(tree) == ["layout", "data"]


def test_rosidl_runtime_py_agrees_where_installed():
    convert_mod = pytest.importorskip("rosidl_runtime_py")
    for msg in (estimates_msg(), joints_msg()):
        assert msg_text.message_to_yaml(msg) == convert_mod.message_to_yaml(msg)
        assert msg_text.message_to_csv(msg) == convert_mod.message_to_csv(msg)


def endpoint(reliability: ReliabilityPolicy, durability: DurabilityPolicy) -> SimpleNamespace:
    return SimpleNamespace(qos_profile=QoSProfile(depth=10, reliability=reliability,
                                                  durability=durability))


def test_echo_qos_adapts_to_the_publishers_as_ros2_does():
    graph = endpoint(ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    volatile = endpoint(ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    qos = choose_qos([graph, graph])
    assert (qos.reliability, qos.durability) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL)
    assert qos.depth == 5  # the sensor_data profile's
    qos = choose_qos([graph, volatile])
    assert (qos.reliability, qos.durability) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    # No publisher known: sensor_data as it is (the preset itself left unchanged).
    qos = choose_qos([])
    assert qos == qos_profile_sensor_data and qos is not qos_profile_sensor_data
    assert (qos.reliability, qos.durability) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE)
    # Any explicit setting: no adapting (ros2 applies only what was given).
    qos = choose_qos([graph], durability="volatile", depth=20)
    assert (qos.reliability, qos.durability, qos.depth) == (
        ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE, 20)


def test_topic_names_expand_like_ros2():
    assert full_topic_name("joint_states") == "/joint_states"
    assert full_topic_name("/plant/hydro_points") == "/plant/hydro_points"
    with pytest.raises(ValueError, match="invalid topic name 'bad name'"):
        full_topic_name("bad name")
