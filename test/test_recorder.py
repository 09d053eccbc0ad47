"""The recorder node: every message in the bag, with sim-time log times, after a drain."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import types
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from graph_harness import spin_until
from rclpy.event_handler import QoSSubscriptionEventType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.bag import recorder as recorder_module
from uw_arm_sim.bag.recorder import Recorder
from uw_arm_sim.graph import convert, middleware, topics
from uw_arm_sim.graph.convert import message_class
from uw_arm_sim.graph.qos import graph_qos
from uw_arm_sim.graph.runtime import fast_executor

REPO = Path(__file__).resolve().parents[1]
MESSAGE_LOST = QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST
RECORDED = [
    topics.CLOCK,
    topics.JOINT_STATES,
    topics.HYDRO_POINTS,
    topics.OCEAN_CURRENT,
    topics.ESTIMATES,
]
STEPS = 40  # 5 topics x 40 steps = 200 messages


def t_ns(k: int) -> int:
    return k * 1_000_000


class StepPublisher:
    """Publishes the RECORDED topics of step k; the stampless ones first on odd k.

    Publishing a step's Float64MultiArray topics before its /clock is the
    reordering the recorder must cope with.
    """

    def __init__(self, node: Node) -> None:
        qos = graph_qos()
        self.pubs = {
            topic: node.create_publisher(message_class(topics.GRAPH_TOPICS[topic]), topic, qos)
            for topic in RECORDED
        }

    def publish(self, k: int) -> None:
        stamp = convert.stamp_from_ns(t_ns(k), Time)
        joints = JointState(name=list(topics.JOINT_NAMES), position=[0.1 * k, -0.1 * k])
        joints.header.stamp = stamp
        plain = {
            topics.HYDRO_POINTS: convert.multiarray_from_points(
                np.full((2, 3), float(k)), Float64MultiArray
            ),
            topics.OCEAN_CURRENT: convert.multiarray_from_points(
                np.full((2, 3), -float(k)), Float64MultiArray
            ),
            topics.ESTIMATES: convert.multiarray_from_vector(
                np.arange(5.0) + k, convert.ESTIMATES_LABEL, Float64MultiArray
            ),
        }
        messages = {**plain, topics.CLOCK: Clock(clock=stamp), topics.JOINT_STATES: joints}
        stamped = [topics.CLOCK, topics.JOINT_STATES]
        for topic in [*plain, *stamped] if k % 2 else [*stamped, *plain]:
            if topic in self.pubs:  # a test may take one away
                self.pubs[topic].publish(messages[topic])

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self.pubs.values())


def assert_bag_holds_steps(path: Path, steps: int) -> None:
    messages = bagio.read_bag(path)
    assert set(messages) == set(RECORDED)
    for topic in RECORDED:
        log_times = [log_time for log_time, _ in messages[topic]]
        assert log_times == [t_ns(k) for k in range(steps)], topic
    arrays = bagio.bag_arrays(path)
    k = np.arange(steps, dtype=np.float64)
    np.testing.assert_array_equal(arrays["q"][:, 0], 0.1 * k)
    np.testing.assert_array_equal(arrays["hydro_points"][:, 0, 0], k)
    np.testing.assert_array_equal(arrays["current"][:, 1, 2], -k)
    np.testing.assert_array_equal(arrays["estimates"][:, 0], k)


def recorder_of_steps(context, bag_path: Path, **params: float) -> Recorder:
    """A recorder of the RECORDED topics to ``bag_path``, with these other parameters."""
    return Recorder(context=context, parameter_overrides=[
        Parameter("bag_path", value=str(bag_path)), Parameter("topics", value=RECORDED),
        *(Parameter(name, value=value) for name, value in params.items())])


@contextmanager
def matched_source(context, recorder: Recorder):
    """A StepPublisher on a node of its own, matched to ``recorder``, both in one
    SingleThreadedExecutor: (publisher, executor); all destroyed at the end."""
    source = Node("step_source", context=context)
    publisher = StepPublisher(source)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(source)
    executor.add_node(recorder)  # for its subscriptions to the plant's topics (a timer)
    try:
        spin_until(executor, publisher.matched)
        yield publisher, executor
    finally:
        executor.shutdown()
        recorder.destroy_node()
        source.destroy_node()


def test_recorder_writes_every_message_with_sim_log_times(context, tmp_path):
    bag_path = tmp_path / "bag"
    recorder = recorder_of_steps(context, bag_path)
    # The graph's topics are volatile: a recorder gets what is published once it has
    # matched. The first half goes out before the recorder spins: it is taken in a
    # burst, all topics at once, in no particular order.
    with matched_source(context, recorder) as (publisher, executor):
        for k in range(STEPS // 2):
            publisher.publish(k)
        spin_until(executor, lambda: sum(recorder.bag.counts.values()) == 5 * (STEPS // 2))
        for k in range(STEPS // 2, STEPS):
            publisher.publish(k)
        # No spinning in between: the drain itself must take what is in flight.
        recorder.drain_and_close(executor)

    assert not recorder.bag.is_open
    assert recorder.bag.counts == {topic: STEPS for topic in RECORDED}
    assert recorder.short_topics() == {}
    assert_bag_holds_steps(bag_path, STEPS)
    assert bagio.bag_info(bag_path)["message_count"] == 5 * STEPS


def test_recorder_takes_in_turns_what_came_while_it_slept(context, tmp_path):
    """take_period_s: a turn sleeps, then takes everything that came meanwhile; the bag
    is the same as when each message is taken as it comes."""
    period = 0.4  # s
    source = Node("step_source", context=context)
    publisher = StepPublisher(source)
    bag_path = tmp_path / "bag"
    recorder = recorder_of_steps(context, bag_path, take_period_s=period, drain_linger_s=0.3)
    taken_at: list[float] = []  # monotonic s of each message written
    write = recorder.bag.write

    def timed_write(*args):
        taken_at.append(time.monotonic())
        return write(*args)

    recorder.bag.write = timed_write
    executor = fast_executor(context)  # as main() spins it
    executor.add_node(source)
    executor.add_node(recorder)
    published_at = []
    try:
        spin_until(executor, publisher.matched)
        deadline = time.monotonic() + 30.0
        for steps in (range(STEPS // 2), range(STEPS // 2, STEPS)):
            published_at.append(time.monotonic())
            for k in steps:
                publisher.publish(k)
            while sum(recorder.bag.counts.values()) < 5 * steps.stop:
                assert time.monotonic() < deadline, recorder.bag.counts
                recorder.take_turn(executor)
        recorder.drain_and_close(executor)
    finally:
        executor.shutdown()
        recorder.destroy_node()
        source.destroy_node()

    assert_bag_holds_steps(bag_path, STEPS)
    assert len(taken_at) == 5 * STEPS
    # Each half was published at once and taken only after a turn's sleep, not as it came.
    first_of_second = taken_at[5 * (STEPS // 2)]
    assert taken_at[0] - published_at[0] >= period
    assert first_of_second - published_at[1] >= period
    assert first_of_second - taken_at[5 * (STEPS // 2) - 1] >= period


class NeverTold:
    """An executor that was told of no message: spin_once waits and takes nothing."""

    def spin_once(self, timeout_sec: float) -> None:
        time.sleep(timeout_sec)


def test_the_drain_records_what_no_executor_callback_took(context, tmp_path):
    """What an executor was never told of (an announcement the middleware's count
    missed) is still in the readers at the drain's end: taken and recorded there."""
    bag_path = tmp_path / "bag"
    recorder = recorder_of_steps(context, bag_path, drain_linger_s=0.3)
    with matched_source(context, recorder) as (publisher, executor):
        executor.remove_node(recorder)  # from now on, no executor takes its messages
        for k in range(STEPS):
            publisher.publish(k)
        recorder.drain_and_close(NeverTold())

    assert recorder.unannounced == 5 * STEPS
    assert_bag_holds_steps(bag_path, STEPS)


def test_every_reader_counts_what_the_middleware_reports_lost(context, tmp_path):
    """Each subscription carries a message-lost handler (the middleware's word that a
    writer gave samples up before this reader had them); its counts add up per topic."""
    recorder = recorder_of_steps(context, tmp_path / "bag")
    try:
        assert topics.OCEAN_CURRENT in {s.topic_name for s in recorder.subs}
        for sub in recorder.subs:
            (handler,) = [h for h in sub.event_handlers if h.event_type == MESSAGE_LOST]
            for change in (3, 2):
                handler.callback(types.SimpleNamespace(total_count_change=change))
        assert recorder.lost == {s.topic_name: 5 for s in recorder.subs}
        recorder.drain_and_close()
    finally:
        recorder.destroy_node()


@pytest.mark.parametrize(("extra", "missing", "short"), [
    (2, topics.CLOCK, False), (3, topics.CLOCK, True), (3, topics.OCEAN_CURRENT, True)])
def test_close_names_the_topics_short_of_the_steps(context, tmp_path, monkeypatch, extra,
                                                  missing, short):
    """``extra`` steps with every topic but ``missing``: up to SHORT_SLACK (2) of them
    are a cut-off end, more are messages lost on the way, and close names the topic
    (/clock too: the recorder counts its steps by the longest topic); then, and only
    then, it looks for a shared-memory port made again under it (the likely cause)."""
    monkeypatch.setattr(middleware, "replaced_shm_ports", lambda: ["fastrtps_port9"])
    monkeypatch.setattr(recorder_module, "PORT_CHECK_S", 3600.0)  # close's look alone
    recorder = recorder_of_steps(context, tmp_path / "bag")
    with matched_source(context, recorder) as (publisher, executor):
        for k in range(STEPS):
            publisher.publish(k)
        del publisher.pubs[missing]  # the node keeps the publisher; it just goes quiet
        for k in range(STEPS, STEPS + extra):
            publisher.publish(k)
        recorder.drain_and_close(executor)
    assert recorder.bag.counts == {t: STEPS + extra * (t != missing) for t in RECORDED}
    expected = {missing: STEPS} if short else {}
    assert recorder.short_topics() == expected
    assert recorder.replaced_ports == (["fastrtps_port9"] if short else [])


def test_a_port_made_again_under_the_recorder_is_found_while_it_records(context, tmp_path,
                                                                       monkeypatch):
    """Every PORT_CHECK_S the recorder looks for a shared-memory port made again under it
    (middleware.replaced_shm_ports, tested on maps in test_middleware) and names each
    such port once, as it is found."""
    found = [["fastrtps_port9"]]
    checks = []

    def replaced_shm_ports() -> list[str]:
        checks.append(1)
        return found[-1]

    monkeypatch.setattr(middleware, "replaced_shm_ports", replaced_shm_ports)
    monkeypatch.setattr(recorder_module, "PORT_CHECK_S", 0.02)
    recorder = recorder_of_steps(context, tmp_path / "bag")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    try:
        spin_until(executor, lambda: len(checks) >= 3)
        assert recorder.replaced_ports == ["fastrtps_port9"]  # once, not once a look
        found.append(["fastrtps_port9", "fastrtps_port12"])
        spin_until(executor, lambda: len(checks) >= 6)
        assert recorder.replaced_ports == ["fastrtps_port9", "fastrtps_port12"]
        recorder.drain_and_close(executor)
    finally:
        executor.shutdown()
        recorder.destroy_node()


def test_drain_and_close_work_without_an_executor_and_twice(context, tmp_path):
    recorder = Recorder(
        context=context,
        parameter_overrides=[
            Parameter("bag_path", value=str(tmp_path / "bag")),
            Parameter("drain_quiet_s", value=0.05),
        ],
    )
    try:
        recorder.drain_and_close()
        recorder.drain_and_close()
    finally:
        recorder.destroy_node()
    info = bagio.bag_info(tmp_path / "bag")
    assert info["message_count"] == 0
    # As with ros2 bag record, a topic enters the bag with its first message.
    assert info["topics"] == []


def test_stampless_messages_take_the_time_of_their_step_not_the_latest_clock(context, tmp_path):
    from rclpy.serialization import serialize_message

    recorder = Recorder(
        context=context,
        parameter_overrides=[
            Parameter("bag_path", value=str(tmp_path / "bag")),
            Parameter("topics", value=[topics.CLOCK, topics.ESTIMATES]),
        ],
    )

    def clock(k: int) -> bytes:
        return serialize_message(Clock(clock=convert.stamp_from_ns(t_ns(k), Time)))

    def estimate(k: int) -> bytes:
        msg = convert.multiarray_from_vector(
            np.full(5, float(k)), convert.ESTIMATES_LABEL, Float64MultiArray
        )
        return serialize_message(msg)

    try:
        # Arrival order: estimate 0 before clock 0; clocks 1, 2 before estimate 1;
        # estimate 3 whose clock never comes.
        recorder.on_step_message(topics.ESTIMATES, estimate(0))
        for k in range(3):
            recorder.on_clock(clock(k))
        for k in range(1, 4):
            recorder.on_step_message(topics.ESTIMATES, estimate(k))
        recorder.close()
    finally:
        recorder.destroy_node()
    messages = bagio.read_bag(tmp_path / "bag")
    assert [t for t, _ in messages[topics.CLOCK]] == [t_ns(0), t_ns(1), t_ns(2)]
    estimates = [(t, m.data[0]) for t, m in messages[topics.ESTIMATES]]
    # The orphan is written at the latest time known rather than dropped.
    assert estimates == [(t_ns(0), 0.0), (t_ns(1), 1.0), (t_ns(2), 2.0), (t_ns(2), 3.0)]


def test_controller_topics_take_the_stamp_of_the_state_they_answer(context, tmp_path):
    """A controller that answers the newest state (real-time timing) skips states: its
    n-th command answers the state its n-th desired state is stamped with, not step n."""
    from rclpy.serialization import serialize_message

    controller = Node("controller", context=context)
    controller.create_publisher(JointState, topics.DESIRED_JOINT_STATES, graph_qos())
    recorder = Recorder(
        context=context,
        parameter_overrides=[
            Parameter("bag_path", value=str(tmp_path / "bag")),
            # The desired states are not recorded, but still time the answers.
            Parameter("topics", value=[topics.CLOCK, topics.EFFORT_COMMANDS,
                                       topics.ESTIMATES]),
        ],
    )
    answered = [0, 1, 3, 4, 7]  # states 2, 5 and 6 were not answered
    recorder.timing = "realtime"  # as a real-time plant answers the recorder's ask

    def clock(k: int) -> bytes:
        return serialize_message(Clock(clock=convert.stamp_from_ns(t_ns(k), Time)))

    def desired(k: int) -> bytes:
        msg = JointState(name=list(topics.JOINT_NAMES), position=[0.0, 0.0])
        msg.header.stamp = convert.stamp_from_ns(t_ns(k), Time)
        return serialize_message(msg)

    def command(k: int) -> bytes:
        return serialize_message(convert.multiarray_from_vector(
            np.full(2, float(k)), convert.effort_label(2), Float64MultiArray))

    def estimate(k: int) -> bytes:
        return serialize_message(convert.multiarray_from_vector(
            np.full(5, float(k)), convert.ESTIMATES_LABEL, Float64MultiArray))

    try:
        assert topics.DESIRED_JOINT_STATES in [sub.topic_name for sub in recorder.subs]
        # Arrival order: the first command before any desired state or /clock; the
        # desired states of 3 and 4 before their commands, that of 7 after its command.
        recorder.on_step_message(topics.EFFORT_COMMANDS, command(0))
        for k in range(8):
            recorder.on_clock(clock(k))
        recorder.on_desired(desired(0))
        recorder.on_step_message(topics.ESTIMATES, estimate(0))
        recorder.on_step_message(topics.EFFORT_COMMANDS, command(1))
        for k in (1, 3, 4):
            recorder.on_desired(desired(k))
        for k in (1, 3, 4, 7):
            recorder.on_step_message(topics.ESTIMATES, estimate(k))
        for k in (3, 4, 7):
            recorder.on_step_message(topics.EFFORT_COMMANDS, command(k))
        recorder.on_desired(desired(7))
        recorder.close()
    finally:
        recorder.destroy_node()
        controller.destroy_node()
    messages = bagio.read_bag(tmp_path / "bag")
    assert topics.DESIRED_JOINT_STATES not in messages
    assert len(messages[topics.CLOCK]) == 8
    for topic in (topics.EFFORT_COMMANDS, topics.ESTIMATES):
        got = [(t, m.data[0]) for t, m in messages[topic]]
        assert got == [(t_ns(k), float(k)) for k in answered], topic


def test_parameter_events_take_the_latest_sim_time_whatever_their_stamp(context, tmp_path):
    """A node not on sim time stamps its parameter events in wall time: the bag's log time
    stays sim time (the latest /clock), so the run's time axis is not torn apart."""
    from rcl_interfaces.msg import ParameterEvent
    from rclpy.serialization import serialize_message

    recorder = Recorder(context=context, parameter_overrides=[
        Parameter("bag_path", value=str(tmp_path / "bag")),
        Parameter("topics", value=[topics.CLOCK, topics.PARAMETER_EVENTS])])
    wall = convert.stamp_from_ns(time.time_ns(), Time)

    def event(node: str) -> bytes:
        return serialize_message(ParameterEvent(stamp=wall, node=node))

    try:
        recorder.on_event(event("/before_any_clock"))
        for k in range(3):
            recorder.on_clock(serialize_message(Clock(clock=convert.stamp_from_ns(t_ns(k),
                                                                                   Time))))
        recorder.on_event(event("/probe"))
        recorder.close()
    finally:
        recorder.destroy_node()
    logged = [(t, m.node, convert.ns_from_stamp(m.stamp))
              for t, m in bagio.read_bag(tmp_path / "bag")[topics.PARAMETER_EVENTS]]
    wall_ns = convert.ns_from_stamp(wall)
    assert logged == [(0, "/before_any_clock", wall_ns), (t_ns(2), "/probe", wall_ns)]


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({}, "bag_path"),
        ({"bag_path": "x", "topics": ["/clock", "/not_in_graph"]}, "/not_in_graph"),
    ],
)
def test_recorder_rejects_bad_parameters(context, tmp_path, overrides, match):
    params = [Parameter(name, value=value) for name, value in overrides.items()]
    with pytest.raises(ValueError, match=match):
        Recorder(context=context, parameter_overrides=params)


def test_recorder_keeps_an_existing_bag_unless_overwrite(context, tmp_path):
    bag_path = tmp_path / "bag"
    bagio.BagWriter(bag_path).open().close()
    params = [Parameter("bag_path", value=str(bag_path)), Parameter("overwrite", value=False)]
    with pytest.raises(FileExistsError, match=str(bag_path)):
        Recorder(context=context, parameter_overrides=params)


_RECORDER_MAIN = ("import sys; from uw_arm_sim.bag.recorder import main; "
                  "sys.exit(main(sys.argv[1:]))")


def recorder_command(how: str, bag_path: Path) -> list[str]:
    if how.startswith("node"):  # what `ros2 run uw_arm recorder --ros-args ...` runs
        args = ["--ros-args", "-p", f"bag_path:={bag_path}", "-p", f"topics:={RECORDED}"]
        if how == "node-long-turns":  # the stop comes while the recorder sleeps
            args += ["-p", "take_period_s:=1.0"]
        return [sys.executable, "-c", _RECORDER_MAIN, *args]
    return [sys.executable, "-m", "uw_arm_sim.cli", "record", "--output", str(bag_path), *RECORDED]


@pytest.mark.parametrize(
    ("how", "signum"),
    [("node", signal.SIGINT), ("node", signal.SIGTERM), ("uwarm", signal.SIGINT),
     ("node-long-turns", signal.SIGINT)],
    ids=["node-SIGINT", "node-SIGTERM", "uwarm-record-SIGINT", "node-SIGINT-long-turns"],
)
@pytest.mark.process
def test_recorder_main_drains_and_closes_on_signal(context, ros_env, tmp_path, how, signum):
    bag_path = tmp_path / "bag"
    pythonpath = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    child = subprocess.Popen(
        recorder_command(how, bag_path), env={**ros_env, "PYTHONPATH": pythonpath}
    )
    source = Node("step_source", context=context)
    publisher = StepPublisher(source)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(source)
    try:
        spin_until(executor, publisher.matched)
        for k in range(STEPS):
            publisher.publish(k)
        # At once: what is still in flight must be drained, not dropped.
        child.send_signal(signum)
        assert child.wait(timeout=30) == 0
    finally:
        child.kill()
        executor.shutdown()
        source.destroy_node()
    assert_bag_holds_steps(bag_path, STEPS)
