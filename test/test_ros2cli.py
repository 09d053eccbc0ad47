"""The real ros2cli against the package: ros2 pkg / run / topic / param / doctor, ./run.sh.

Only where a ROS 2 install puts ``ros2`` on PATH (the venv's PyPI wheels have no
ros2cli; CI has none): the tests skip with that reason. test.sh puts the venv first on
AMENT_PREFIX_PATH, so ros2 finds uw_arm. Every call passes --no-daemon (a daemon would
outlive the test's ROS domain), and every check waits on a condition with a deadline: a
fresh ros2 process has to discover the graph first (``--spin-time``), so a listing or a
parameter call is repeated until it holds.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
import uuid
from pathlib import Path

import pytest
import yaml

from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import PARAMS
from uw_arm_sim.harness.processes import Processes, signal_group

REPO = Path(__file__).resolve().parent.parent

pytestmark = [
    pytest.mark.process,
    pytest.mark.skipif(shutil.which("ros2") is None,
                       reason="no ros2 executable on PATH (ros2cli is not installed)"),
]

#: How long a ros2 call looks for the graph before it answers (ros2cli's --spin-time).
SPIN = ["--no-daemon", "--spin-time", "2"]
DEADLINE_S = 60.0


def ros2(args: list[str], env: dict[str, str], timeout: float = 60.0
         ) -> subprocess.CompletedProcess:
    return subprocess.run(["ros2", *args], env=env, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def until(call, holds, deadline_s: float = DEADLINE_S):
    """Repeat ``call()`` until ``holds(result)``; the last result (asserted to hold)."""
    deadline = time.monotonic() + deadline_s
    while True:
        result = call()
        if holds(result):
            return result
        assert time.monotonic() < deadline, f"never held: {result}"


@pytest.fixture
def env(ros_env):
    return ros_env


@pytest.fixture
def processes(env):
    """Processes started by ``ros2 run``; each group Ctrl-C'd at the end, none left."""
    procs = Processes(env, ros2_run=True)
    yield procs
    procs.stop(grace=15.0)
    assert procs.left_running() == [], "a node or ros2 run wrapper was left running"


def start(processes: Processes, node: str, *args: str, log: Path | None = None):
    common = ["--ros-args", "--params-file", str(PARAMS)]
    out = log.open("wb") if log else subprocess.DEVNULL
    return processes.start(node, *common, *args, stdout=out, stderr=subprocess.STDOUT)


@pytest.fixture
def graph(processes, tmp_path):
    """recorder, ocean, controller and a long-running plant, each from ros2 run."""
    readers = ["-p", "min_subscriptions:=2"]
    procs = {
        "recorder": processes.start("recorder", "--ros-args", "-p",
                                    f"recorder:bag_path:={tmp_path / 'bag'}",
                                    stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
        "ocean": start(processes, "ocean", *readers),
        "controller": start(processes, "controller", *readers),
        "plant": start(processes, "plant", *readers, "-p", "plant:steps:=10000000",
                       log=tmp_path / "plant.log"),
    }
    deadline = time.monotonic() + DEADLINE_S
    while "peers matched" not in (tmp_path / "plant.log").read_text(errors="replace"):
        assert procs["plant"].poll() is None, (tmp_path / "plant.log").read_text()
        assert time.monotonic() < deadline, "the graph never started"
        time.sleep(0.05)
    yield procs
    for proc in procs.values():  # Ctrl-C, as in each node's terminal
        signal_group(proc, signal.SIGINT)
    status = {name: proc.wait(timeout=60) for name, proc in procs.items()}
    assert status == dict.fromkeys(procs, 0)  # ros2 run reports the node's status


def test_ros2_pkg_executables_lists_the_nodes(env):
    out = ros2(["pkg", "executables", "uw_arm"], env)
    assert out.returncode == 0, out.stderr
    assert set(out.stdout.split("\n")) >= {"uw_arm controller", "uw_arm ocean",
                                           "uw_arm plant", "uw_arm recorder",
                                           "uw_arm composed"}


def test_ros2_topic_list_shows_every_graph_topic(graph, env):
    wanted = {f"{topic} [{msgtype}]" for topic, msgtype in
              {**topics.GRAPH_TOPICS, **topics.LATCHED_TOPICS}.items()}
    until(lambda: ros2(["topic", "list", "-t", *SPIN], env),
          lambda out: wanted <= set(out.stdout.splitlines()))


def test_ros2_topic_echo_prints_current_messages_without_loss(graph, env):
    for topic in (topics.ESTIMATES, topics.CLOCK):
        out = until(lambda topic=topic: ros2(["topic", "echo", "--once", *SPIN, topic], env),
                    lambda out: out.returncode == 0 and "---" in out.stdout)
        assert "lost" not in (out.stdout + out.stderr).lower(), out.stderr
        doc = yaml.safe_load(out.stdout.split("---")[0])
        if topic == topics.ESTIMATES:
            assert doc["layout"]["dim"][0]["label"] == "a1,a2,a3,b1,b2"
            assert len(doc["data"]) == 5
        else:
            assert doc["clock"]["sec"] >= 0


def test_ros2_topic_hz_measures_the_clock(graph, env):
    hz = subprocess.Popen(["ros2", "topic", "hz", "--window", "100", topics.CLOCK], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          start_new_session=True, stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + DEADLINE_S
        for line in hz.stdout:
            if line.startswith("average rate:"):
                rate = float(line.split(":")[1])
                break
            assert time.monotonic() < deadline, "no rate from ros2 topic hz"
        assert rate > 10.0  # lockstep steps: hundreds to thousands a second
    finally:
        signal_group(hz, signal.SIGINT)
        hz.communicate(timeout=30)


def test_ros2_topic_pub_with_default_qos_is_answered(processes, env):
    # The controller alone: a `ros2 topic pub` of a joint state (reliable, volatile: the
    # default) is answered on /arm/effort_commands, which `ros2 topic echo` reads.
    start(processes, "controller")
    echo = subprocess.Popen(["ros2", "topic", "echo", "--once", *SPIN, topics.EFFORT_COMMANDS,
                             "std_msgs/msg/Float64MultiArray"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        state = ("{header: {stamp: {sec: 1}}, name: [joint1, joint2], position: [0.1, 0.2], "
                 "velocity: [0.0, 0.0]}")

        # -w 1: once the controller's reader has matched (it reads from the start, and
        # answers once its answer reaches echo); --keep-alive 3: the writer stays while a
        # reader that matched it a moment after it saw the reader takes the sample (on the
        # writer's next heartbeat), rather than leaving 0.1 s after it
        def publish():
            return ros2(["topic", "pub", "--once", "-w", "1", "--max-wait-time-secs", "50",
                         "--keep-alive", "3", topics.JOINT_STATES, "sensor_msgs/msg/JointState",
                         state], env, timeout=DEADLINE_S)

        assert publish().returncode == 0
        out, err = echo.communicate(timeout=DEADLINE_S)
    finally:
        if echo.poll() is None:
            signal_group(echo, signal.SIGINT)
            echo.communicate(timeout=30)
    doc = yaml.safe_load(out.split("---")[0])
    assert doc["layout"]["dim"][0]["label"] == "joint1,joint2" and len(doc["data"]) == 2


def param(env, *args: str) -> subprocess.CompletedProcess:
    """A ros2 param call, repeated while the node is not found yet (discovery)."""
    return until(lambda: ros2(["param", *args[:1], *SPIN, *args[1:]], env),
                 lambda out: "Node not found" not in out.stdout + out.stderr)


def test_ros2_param_set_valid_invalid_and_read_only(graph, env):
    out = param(env, "get", "/controller", "mode")
    assert out.stdout == "String value is: adaptive_robust\n", out
    out = param(env, "set", "/controller", "eps", "0.02")
    assert "Set parameter successful" in out.stdout, out
    assert param(env, "get", "/controller", "eps").stdout == "Double value is: 0.02\n"
    out = param(env, "set", "/controller", "eps", "-1.0")  # beyond its descriptor's range
    assert "Setting parameter failed: Parameter eps out of range Min: 0.0" in out.stderr, out
    out = param(env, "set", "/controller", "eps", "0.0")  # in the range; the law refuses it
    assert "Setting parameter failed: eps must be positive" in out.stderr, out
    assert param(env, "get", "/controller", "eps").stdout == "Double value is: 0.02\n"
    for node, name, value in (("/plant", "m1", "-3.0"), ("/plant", "real_time_factor", "0.1"),
                              ("/controller", "dt", "0.002")):
        out = param(env, "set", node, name, value)
        assert f"Setting parameter failed: Trying to set a read-only parameter: {name}" \
            in out.stderr, out
        assert "successful" not in out.stdout


def graph_warnings(out: subprocess.CompletedProcess) -> list[str]:
    """ros2 doctor's pub/sub warnings about the graph's topics."""
    ours = (*topics.GRAPH_TOPICS, *topics.LATCHED_TOPICS)
    return [line for line in (out.stdout + out.stderr).splitlines()
            if "without" in line and any(line.rstrip(".").endswith(t) for t in ours)]


def test_ros2_doctor_warns_of_nothing_the_graph_causes(graph, env):
    # ros2 doctor counts each topic's endpoints with a fresh node, which may not have
    # discovered them all yet (then it warns about whatever it missed): a warning the
    # graph causes (as /plant/arm_description's reader without a publisher did) is in
    # every run, so one run without any is the proof.
    try:
        until(lambda: ros2(["doctor"], env, timeout=120), lambda out: not graph_warnings(out),
              deadline_s=180)
    finally:
        ros2(["daemon", "stop"], env)


def test_run_sh_with_ros2_on_path_completes(tmp_path, env):
    """run.sh starts the nodes with ros2 run when ros2 is on PATH (run.sh is another
    engineer's: a failure here that is run.sh's own is reported as such)."""
    name = f"test_ros2cli_{uuid.uuid4().hex[:8]}"
    scenario = tmp_path / f"{name}.yaml"
    shutil.copy(PARAMS, scenario)
    log = tmp_path / "run.log"
    with log.open("wb") as out:
        run = subprocess.Popen(["bash", str(REPO / "run.sh"), str(scenario)], env=env,
                               stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        rc = run.wait(timeout=300)  # two 3 s runs and the figures take about a minute
        text = log.read_text(errors="replace")
        assert rc == 0, text[-4000:]
        assert "adaptive_robust" in text and "baseline" in text
        for mode in ("adaptive_robust", "baseline"):
            assert (REPO / "bags" / name / mode / "metadata.yaml").is_file()
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGINT)
            try:
                run.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(run.pid, signal.SIGKILL)
                run.wait()
        shutil.rmtree(REPO / "bags" / name, ignore_errors=True)
        shutil.rmtree(REPO / "figures" / name, ignore_errors=True)


@pytest.mark.parametrize("exe", ["plant", "controller", "ocean", "recorder", "composed"])
def test_ros2_run_help_prints_the_usage_and_starts_no_node(exe, env):
    out = ros2(["run", "uw_arm", exe, "--help"], env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f"usage: {exe}"), out.stdout[:300]
    assert "range" in out.stdout


def test_a_controller_alone_reads_joint_states_and_describes_its_parameters(processes, env):
    start(processes, "controller")
    until(lambda: ros2(["topic", "info", topics.JOINT_STATES, *SPIN], env),
          lambda out: "Subscription count: 1" in out.stdout)
    out = until(lambda: ros2(["param", "describe", "/controller", "eps", *SPIN], env),
                lambda out: out.returncode == 0 and "Min value" in out.stdout)
    assert "boundary layer of the robust term (28), rad/s; range > 0" in out.stdout, out.stdout
    assert "Min value: 0.0" in out.stdout, out.stdout


def test_a_namespace_moves_every_topic_of_a_node(processes, env):
    start(processes, "plant", "-r", "__ns:=/left")
    wanted = {f"/left{topic}" for topic in (topics.JOINT_STATES, topics.CLOCK,
                                            topics.ROBOT_DESCRIPTION, topics.EFFORT_COMMANDS)}
    out = until(lambda: ros2(["topic", "list", *SPIN], env),
                lambda out: wanted <= set(out.stdout.splitlines()))
    assert topics.JOINT_STATES not in out.stdout.splitlines()
