"""A short bag is a failed run: the recorder's verdict, kept with the bag, and its readers.

:func:`integrity.judge` says what a recording holds of what was published, per graph
topic: in lockstep every topic has one message a step, so a topic more than SHORT_SLACK
short of the longest lost messages on the way; in real time a peer answers the steps it
keeps up with, so only the topics one node publishes together are compared; a message
the middleware reported lost is a failure in either. The recorder writes the verdict
into metadata.yaml's custom_data; ``uwarm info`` marks such a bag, ``uwarm plot`` refuses
it unless ``--allow-damaged`` (then its table says "incomplete" in place of its errors),
and ``python -m uw_arm_sim.bag.integrity`` (run.sh's check) exits 1 naming the topics.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uw_arm_sim import cli
from uw_arm_sim.bag import bagio, integrity
from uw_arm_sim.graph import convert, topics

T = bagio.TYPESTORE.types
STEPS = 200


def lockstep_counts(steps: int = STEPS) -> dict[str, int]:
    return dict.fromkeys(topics.GRAPH_TOPICS, steps)


def test_lockstep_a_topic_short_of_the_steps_is_incomplete_naming_it():
    held = lockstep_counts() | {topics.OCEAN_CURRENT: 150}
    verdict = integrity.judge(held, {}, "lockstep")
    assert not verdict.complete
    assert verdict.short() == {topics.OCEAN_CURRENT: 150}
    assert verdict.describe() == f"incomplete: {topics.OCEAN_CURRENT} 150 of 200"
    # A cut-off last step (a stop) may lack SHORT_SLACK messages and the run is whole;
    # with the timing unknown the recorder judges by lockstep's rule, the plant's default.
    cut = lockstep_counts() | {topics.ESTIMATES: STEPS - integrity.SHORT_SLACK}
    assert integrity.judge(cut, {}, "lockstep").complete
    assert not integrity.judge(held, {}, None).complete
    assert integrity.judge(lockstep_counts(), {}, "lockstep").describe() == "complete"


def test_real_time_a_peer_answering_fewer_steps_is_whole_a_topic_short_of_its_own_is_not():
    controller = dict.fromkeys((topics.EFFORT_COMMANDS, topics.ESTIMATES,
                                topics.DESIRED_JOINT_STATES), 120)
    held = lockstep_counts() | controller
    verdict = integrity.judge(held, {}, "realtime")
    assert verdict.complete, verdict.describe()
    assert verdict.published[topics.EFFORT_COMMANDS] == 120  # what the controller sent
    assert verdict.published[topics.CLOCK] == STEPS
    short = held | {topics.ESTIMATES: 100}
    assert integrity.judge(short, {}, "realtime").short() == {topics.ESTIMATES: 100}
    # The same answers in lockstep: every topic one a step
    assert set(integrity.judge(held, {}, "lockstep").short()) == set(controller)


@pytest.mark.parametrize("timing", ["lockstep", "realtime", None])
def test_a_message_the_middleware_reported_lost_is_a_failure_in_either_timing(timing):
    verdict = integrity.judge(lockstep_counts(), {topics.JOINT_STATES: 3}, timing)
    assert not verdict.complete
    assert verdict.describe() == \
        f"incomplete: {topics.JOINT_STATES} 3 lost (the middleware reported)"


def test_the_verdict_kept_in_custom_data_reads_back_as_held_of_published():
    held = lockstep_counts() | {topics.JOINT_STATES: 150}
    data = integrity.judge(held, {topics.JOINT_STATES: 50}, "realtime").custom_data()
    assert data[integrity.TIMING] == "realtime"
    assert data[integrity.LOST] == f"{topics.JOINT_STATES} 50"
    counts = integrity.parse_counts(data[integrity.HELD])
    assert counts[topics.JOINT_STATES] == (150, STEPS)
    assert counts[topics.OCEAN_CURRENT] == (STEPS, STEPS)
    assert set(counts) == set(topics.GRAPH_TOPICS)


def write_run(path: Path, cut: dict[str, int], timing: str = "lockstep") -> Path:
    """STEPS steps of /clock, /joint_states and the desired states, each topic in ``cut``
    cut to that many messages, with the verdict the recorder would give."""
    held = {}
    with bagio.BagWriter(path) as bag:
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.DESIRED_JOINT_STATES):
            bag.add_topic(topic, topics.GRAPH_TOPICS[topic])
            held[topic] = cut.get(topic, STEPS)
        for k in range(STEPS):
            ns = k * 1_000_000
            stamp = convert.stamp_from_ns(ns, T["builtin_interfaces/msg/Time"])
            if k < held[topics.CLOCK]:
                bag.write_message(topics.CLOCK, ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            for topic, scale in ((topics.JOINT_STATES, 1.0),
                                 (topics.DESIRED_JOINT_STATES, 1.01)):
                if k >= held[topic]:
                    continue
                q = scale * np.array([0.3 * np.sin(k / 50), 0.2 * np.cos(k / 70)])
                bag.write_message(topic, ns, T["sensor_msgs/msg/JointState"](
                    header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=""),
                    name=["joint1", "joint2"], position=q, velocity=np.zeros(2),
                    effort=np.zeros(2)))
        for key, value in integrity.judge(held, {}, timing).custom_data().items():
            bag.set_custom_data(key, value)
    return path


def test_info_marks_an_incomplete_bag_and_plot_refuses_it_unless_allowed(tmp_path, capsys):
    bag = write_run(tmp_path / "run", {topics.DESIRED_JOINT_STATES: 120})
    statement = f"incomplete: {topics.DESIRED_JOINT_STATES} 120 of 200 messages held"
    report = integrity.check_bag(bag)
    assert not report.damaged and report.refused
    assert report.held_of_published[topics.DESIRED_JOINT_STATES] == (120, STEPS)

    assert cli.main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    (line,) = [x for x in out.splitlines() if x.startswith("INCOMPLETE: ")]
    assert statement in line and str(bag) in line
    (counted,) = [x for x in out.splitlines() if x.startswith("Held/published: ")]
    assert f"{topics.DESIRED_JOINT_STATES} 120/200" in counted and \
        f"{topics.CLOCK} 200/200" in counted, counted

    assert cli.main(["plot", str(bag), "--out", str(tmp_path / "fig")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("uwarm plot: error: ") and statement in err and \
        "--allow-damaged" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "fig").exists()

    assert cli.main(["plot", str(bag), "--allow-damaged", "--label", "short_run",
                     "--out", str(tmp_path / "fig")]) == 0
    captured = capsys.readouterr()
    row = next(x for x in captured.out.splitlines() if x.startswith("short_run "))
    assert row.split()[2:4] == ["incomplete", "-"], row
    assert f"short_run: {bag}: {statement}" in captured.out
    assert statement in captured.err

    assert integrity.main([str(bag)]) == 1
    assert capsys.readouterr().out.startswith(statement)


def test_a_whole_run_is_not_marked(tmp_path, capsys):
    bag = write_run(tmp_path / "run", {})
    assert not integrity.check_bag(bag).refused
    assert integrity.main([str(bag)]) == 0
    assert cli.main(["info", str(bag)]) == 0
    assert "INCOMPLETE" not in capsys.readouterr().out
    assert "incomplete" not in bagio.bag_arrays(bag)


@pytest.mark.process
def test_a_real_time_runs_bag_says_what_it_holds_of_what_was_published(tmp_path, ros_env):
    """The recorder asks the plant its timing and keeps, per topic, held/published: a
    real-time run's controller answers the states it keeps up with, and its bag is whole
    when each of its topics holds as many as the others."""
    from uw_arm_sim.harness.lockstep import Graph

    graph = Graph(tmp_path / "bag", "baseline", ros_env, 300,
                  plant_params=["timing:=realtime", "real_time_factor:=0.5"])
    with graph:
        status = graph.finish(timeout=120)
    assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail()
    report = integrity.check_bag(graph.bag)
    custom = integrity.read_metadata(graph.bag)[0]["custom_data"]
    assert custom[integrity.TIMING] == "realtime"
    assert custom[integrity.VERDICT] == "complete", graph.logs_tail()
    counts = report.held_of_published
    assert set(counts) == set(topics.GRAPH_TOPICS)
    assert counts[topics.JOINT_STATES] == (301, 301)
    answers = counts[topics.EFFORT_COMMANDS]
    assert 0 < answers[0] <= 301 and answers[0] == answers[1], counts
