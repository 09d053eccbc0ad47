"""Integration: ``composed``, the four nodes in one process, as an installed executable.

Its bag equals the one-process reference as the four processes' does (1e-12), from step 0,
in either mode, and with the controller in a process of its own (--without controller); a
refused parameter or argument leaves an existing bag as it was; Ctrl-C ends it with a
closed bag and nothing left running.
"""
from __future__ import annotations

import signal
import subprocess
import time

import pytest
from graph_harness import assert_bag_is_reference
from test_clean_ends import assert_clean

from uw_arm_sim.bag import bagio
from uw_arm_sim.bag.integrity import SHORT_SLACK
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import PARAMS, PEER_TIMEOUT_S, reference, topic_counts
from uw_arm_sim.harness.processes import Processes, ros2

pytestmark = pytest.mark.process

STEPS = 300


def composed_args(bag, *params: str) -> list[str]:
    return ["--ros-args", "--params-file", str(PARAMS), "-p", f"recorder:bag_path:={bag}",
            "-p", f"plant:peer_timeout:={PEER_TIMEOUT_S}",
            "-p", f"plant:start_timeout:={PEER_TIMEOUT_S}",
            *(a for p in params for a in ("-p", p))]


def run(processes: Processes, *args: str, timeout: float = 120.0, **popen) -> tuple[int, str]:
    proc = processes.start("composed", *args, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, **popen)
    out, _ = proc.communicate(timeout=timeout)
    return proc.returncode, out


@pytest.mark.parametrize("mode", ["adaptive_robust", "baseline"])
def test_composed_graph_equals_the_one_process_reference(tmp_path, ros_env, mode):
    processes = Processes(ros_env)
    bag = tmp_path / mode
    try:
        status, out = run(processes, *composed_args(
            bag, f"plant:steps:={STEPS}", f"controller:mode:={mode}"))
    finally:
        processes.stop()
    assert status == 0, out
    assert "in one process" in out and f"finished at step {STEPS}" in out, out
    assert "topics short" not in out and "WARN" not in out, out
    assert topic_counts(bag) == dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1)
    assert_bag_is_reference(bag, reference(mode, STEPS))
    assert processes.left_running() == []


def test_a_refused_parameter_leaves_the_bag_as_it_was(tmp_path, ros_env):
    processes = Processes(ros_env)
    bag = tmp_path / "bag"
    try:
        assert run(processes, *composed_args(bag, "plant:steps:=20"))[0] == 0
        before = {p.name: p.read_bytes() for p in bag.iterdir()}
        status, out = run(processes, *composed_args(bag, "plant:steps:=-1"))
        assert status == 2, out
        # the descriptor's range refuses it first (rclpy), before RunParams would
        assert "composed: plant: bad parameter: parameter 'steps' = -1: out of range (min 0)" \
            in out, out
        assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
        status, out = run(processes, *composed_args(bag, "recorder:overwrite:=false"))
        assert status == 2, out
        assert "composed: recorder: bad parameter:" in out and str(bag) in out, out
        assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
        status, out = run(processes, "--without", "plant", *composed_args(bag))
        assert status == 2, out
        assert "composed: error: argument --without: invalid choice: 'plant'" in out, out
        assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    finally:
        processes.stop()
    assert processes.left_running() == []


def test_without_the_controller_it_runs_against_one_in_another_process(tmp_path, ros_env):
    """A user's own controller in its own process: here the project's, as run.sh starts it
    (its answers matched by the recorder too before the first)."""
    processes = Processes(ros_env)
    bag = tmp_path / "bag"
    try:
        controller = processes.start(
            "controller", "--ros-args", "--params-file", str(PARAMS),
            "-p", "controller:min_subscriptions:=2", stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True)
        status, out = run(processes, "--without", "controller",
                          *composed_args(bag, f"plant:steps:={STEPS}"))
        assert status == 0, out
        assert "ocean, plant, recorder in one process, without controller" in out, out
        assert "[controller]" not in out and "topics short" not in out, out
        processes.signal(controller, signal.SIGINT)
        controller_out, _ = controller.communicate(timeout=60)
        assert controller.returncode == 0, controller_out
    finally:
        processes.stop()
    assert topic_counts(bag) == dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1)
    assert_bag_is_reference(bag, reference("adaptive_robust", STEPS))
    assert processes.left_running() == []


def test_without_the_recorder_it_needs_no_bag_path(tmp_path, ros_env):
    processes = Processes(ros_env)
    try:
        status, out = run(processes, "--without", "recorder", "--ros-args", "--params-file",
                          str(PARAMS), "-p", "plant:steps:=50", cwd=tmp_path)
    finally:
        processes.stop()
    assert status == 0, out
    assert "ocean, controller, plant in one process, without recorder" in out, out
    assert "finished at step 50" in out and "[recorder]" not in out, out
    assert list(tmp_path.iterdir()) == []
    assert processes.left_running() == []


@pytest.mark.parametrize(("sig", "ros2_run"), [
    (signal.SIGINT, False), (signal.SIGTERM, False),
    pytest.param(signal.SIGINT, True, marks=pytest.mark.skipif(
        ros2() is None, reason="no ros2 executable (ros2cli is not installed)"))],
    ids=["SIGINT", "SIGTERM", "ros2 run, SIGINT"])
def test_a_signal_ends_a_composed_run_with_a_closed_bag(tmp_path, ros_env, sig, ros2_run):
    processes = Processes(ros_env, ros2_run=ros2_run)
    bag, log = tmp_path / "bag", tmp_path / "composed.log"
    try:
        with log.open("wb") as out:
            proc = processes.start("composed", *composed_args(bag, "plant:steps:=1000000"),
                                   stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60.0
        while "peers matched" not in log.read_text(errors="replace"):
            assert proc.poll() is None, log.read_text(errors="replace")
            assert time.monotonic() < deadline, log.read_text(errors="replace")
            time.sleep(0.02)
        processes.signal(proc, sig)
        assert proc.wait(timeout=60) == 0, log.read_text(errors="replace")
    finally:
        processes.stop()
    text = log.read_text(errors="replace")
    assert "interrupted at step" in text and "of 1000000: the run did not finish" in text, text
    assert "closed " in text, text
    assert_clean(text, "composed")
    counts = topic_counts(bag)  # the bag is closed: its summary reads
    assert min(counts.values()) >= 1, counts
    assert max(counts.values()) - min(counts.values()) <= SHORT_SLACK and \
        "topics short" not in text, counts
    assert bagio.bag_arrays(bag)["t"][0] == 0.0
    assert processes.left_running() == []
