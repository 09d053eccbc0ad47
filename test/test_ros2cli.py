"""The real ros2cli against the package: ros2 pkg / run / topic / param.

Only where a ROS 2 install puts ``ros2`` on PATH (the venv's PyPI wheels have no
ros2cli); test.sh puts the venv first on AMENT_PREFIX_PATH, so ros2 finds uw_arm.
Every call passes --no-daemon: a daemon would outlive the test's ROS domain.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from uw_arm_sim.graph import topics

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(shutil.which("ros2") is None,
                       reason="no ros2 executable on PATH (ros2cli is not installed)"),
]

PARAMS = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"


def ros2(args: list[str], env: dict[str, str], timeout: float = 60.0) -> str:
    out = subprocess.run(["ros2", *args], env=env, capture_output=True, text=True,
                         timeout=timeout)
    assert out.returncode == 0, f"ros2 {' '.join(args)}: {out.stdout}{out.stderr}"
    return out.stdout


def until(condition, deadline_s: float = 30.0):
    """Call ``condition`` until it returns something truthy; that value."""
    deadline = time.monotonic() + deadline_s
    while True:
        value = condition()
        if value or time.monotonic() > deadline:
            return value


@pytest.fixture
def env(ros_env):
    return ros_env


def test_ros2_pkg_executables_lists_the_nodes(env):
    out = ros2(["pkg", "executables", "uw_arm"], env)
    assert set(out.split("\n")) >= {"uw_arm controller", "uw_arm ocean", "uw_arm plant",
                                    "uw_arm recorder"}


@pytest.fixture
def graph(env):
    """ocean and controller from ros2 run, and a plant that runs a long time."""
    common = ["--ros-args", "--params-file", str(PARAMS)]
    procs = [subprocess.Popen(["ros2", "run", "uw_arm", exe, *common, *extra], env=env)
             for exe, extra in (("ocean", []), ("controller", []),
                                ("plant", ["-p", "plant:steps:=100000"]))]
    yield procs
    for proc in procs:
        proc.send_signal(signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_ros2_topic_list_and_echo_see_the_graph(graph, env):
    def listed():
        lines = ros2(["topic", "list", "-t", "--no-daemon"], env).splitlines()
        return lines if f"{topics.ESTIMATES} [std_msgs/msg/Float64MultiArray]" in lines else None

    lines = until(listed)
    assert lines, "the graph's topics never showed in ros2 topic list"
    for topic, msgtype in topics.GRAPH_TOPICS.items():
        assert f"{topic} [{msgtype}]" in lines
    out = ros2(["topic", "echo", "--once", "--no-daemon", topics.ESTIMATES], env)
    doc = yaml.safe_load(out.split("---")[0])
    assert doc["layout"]["dim"][0]["label"] == "a1,a2,a3,b1,b2"
    assert len(doc["data"]) == 5


def test_ros2_param_get_and_set_on_the_controller(graph, env):
    def got():
        out = subprocess.run(["ros2", "param", "get", "--no-daemon", "/controller", "mode"],
                             env=env,
                             capture_output=True, text=True, timeout=60)
        return out.stdout if out.returncode == 0 else None

    assert until(got) == "String value is: adaptive_robust\n"
    assert "Set parameter successful" in ros2(
        ["param", "set", "--no-daemon", "/controller", "eps", "0.02"], env)
    assert ros2(["param", "get", "--no-daemon", "/controller", "eps"], env) == \
        "Double value is: 0.02\n"
