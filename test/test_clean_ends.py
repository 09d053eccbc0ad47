"""Clean ends: SIGINT and SIGTERM end every node with status 0, no traceback, no FATAL
line, and nothing the test started is left running (PIDs and process groups checked),
whether the nodes were started from lib/uw_arm/ or by ``ros2 run`` (where ros2 is).
"""
from __future__ import annotations

import signal
import subprocess
import time

import pytest

from uw_arm_sim.bag import bagio
from uw_arm_sim.harness.lockstep import PARAMS, STEPS, Graph
from uw_arm_sim.harness.processes import Processes, ros2

pytestmark = pytest.mark.process

NEEDS_ROS2 = pytest.mark.skipif(ros2() is None,
                                reason="no ros2 executable (ros2cli is not installed)")
#: What must never be in a node's output after a signal.
UNCLEAN = ("Traceback", "[FATAL]", "KeyboardInterrupt", "Exception in")


def assert_clean(text: str, who: str) -> None:
    for word in UNCLEAN:
        assert word not in text, f"{who}: {word!r} in its output:\n{text}"


def wait_for_node(name: str, env: dict[str, str], proc: subprocess.Popen,
                  deadline_s: float = 30.0) -> None:
    """Until ``name`` is on the graph (a probe in a process of its own, so the test's
    process keeps no node on the domain)."""
    probe = ("import rclpy, sys, time\nrclpy.init()\nn = rclpy.create_node('_probe')\n"
             "t = time.monotonic() + float(sys.argv[2])\n"
             "while sys.argv[1] not in n.get_node_names() and time.monotonic() < t:\n"
             "    rclpy.spin_once(n, timeout_sec=0.05)\n"
             "sys.exit(0 if sys.argv[1] in n.get_node_names() else 1)\n")
    import sys
    out = subprocess.run([sys.executable, "-c", probe, name, str(deadline_s)], env=env,
                         capture_output=True, text=True, timeout=deadline_s + 30)
    assert proc.poll() is None, f"{name} exited {proc.returncode}"
    assert out.returncode == 0, f"{name} never showed on the graph: {out.stderr}"


def node_args(node: str, tmp_path) -> list[str]:
    if node == "recorder":
        return ["--ros-args", "-p", f"recorder:bag_path:={tmp_path / 'bag'}"]
    return ["--ros-args", "--params-file", str(PARAMS), "-p", "plant:steps:=100000"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("node", ["plant", "controller", "ocean", "recorder"])
def test_a_signal_ends_a_waiting_node_cleanly(tmp_path, ros_env, node, sig):
    processes = Processes(ros_env)
    try:
        proc = processes.start(node, *node_args(node, tmp_path), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
        wait_for_node(node, ros_env, proc)
        processes.signal(proc, sig)
        out, _ = proc.communicate(timeout=60)
        assert proc.returncode == 0, out
        assert_clean(out, node)
        if node == "plant":
            assert "interrupted at step 0 of 100000: the run did not finish" in out, out
    finally:
        processes.stop(grace=5.0)
    assert processes.left_running() == []


def interrupt_running_graph(tmp_path, env, ros2_run: bool, sig: int) -> None:
    """A long run, Ctrl-C'd (every group at once, as a terminal does) while it steps."""
    bag = tmp_path / "bag"
    graph = Graph(bag, "adaptive_robust", env, steps=100000, ros2_run=ros2_run)
    with graph:
        graph.wait_for_log("plant", "peers matched")
        # Stepping: wait until the recorder has flushed some steps (its first flush).
        mcap = bag / f"{bag.name}.mcap"
        deadline = time.monotonic() + 60
        while not (mcap.exists() and mcap.stat().st_size > 20_000):
            assert time.monotonic() < deadline, graph.logs_tail()
            assert graph.procs["plant"].poll() is None, graph.logs_tail()
            time.sleep(0.05)
        for node in graph.nodes:
            graph.signal(node, sig)
        status = {node: graph.procs[node].wait(timeout=60) for node in graph.nodes}
        assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail(40)
    for node in graph.nodes:
        assert_clean(graph.log(node), node)
    assert "interrupted at step" in graph.log("plant"), graph.log("plant")
    assert "finished at step" not in graph.log("plant")
    assert graph.processes.left_running() == [], "processes left running"
    assert bagio.bag_info(bag)["message_count"] > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_ends_a_running_graph_cleanly(tmp_path, ros_env, sig):
    interrupt_running_graph(tmp_path, ros_env, ros2_run=False, sig=sig)


@NEEDS_ROS2
def test_ctrl_c_ends_a_graph_started_by_ros2_run_and_leaves_nothing(tmp_path, ros_env):
    interrupt_running_graph(tmp_path, ros_env, ros2_run=True, sig=signal.SIGINT)


def test_a_completed_run_is_told_from_an_interrupted_one(tmp_path, ros_env):
    with Graph(tmp_path / "bag", "adaptive_robust", ros_env, steps=STEPS) as graph:
        status = graph.finish()
        assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail(40)
    assert f"finished at step {STEPS}" in graph.log("plant")
    assert "interrupted" not in graph.log("plant")
    for node in graph.nodes:
        assert_clean(graph.log(node), node)
    assert graph.processes.left_running() == []
