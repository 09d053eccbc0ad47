"""What every installed executable (plant, controller, ocean, recorder, composed, viz) says
before it runs: ``--help`` (its usage and every parameter with its default and range,
exit 0, no node started: nothing on the domain), a start-up parameter of the wrong type
or out of range (one line, exit 2, no traceback), and the inputs a node reads from the
start (a controller alone shows its /joint_states reader)."""
from __future__ import annotations

import subprocess
import time

import pytest

from uw_arm_sim.graph import topics
from uw_arm_sim.harness.processes import command

pytestmark = pytest.mark.process

EXECUTABLES = ("plant", "controller", "ocean", "recorder", "composed", "viz")


@pytest.mark.parametrize("exe", EXECUTABLES)
def test_help_prints_usage_and_parameters_and_starts_no_node(exe, ros_env, context):
    from rclpy.node import Node

    probe = Node("help_probe", context=context)
    try:
        out = subprocess.run([*command(exe), "--help"], env=ros_env, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert out.stdout.startswith(f"usage: {exe}"), out.stdout[:200]
        assert "min_subscriptions" in out.stdout or exe in ("recorder", "viz")
        assert "take_period_s" in out.stdout or exe not in ("recorder", "composed")
        assert "range" in out.stdout  # e.g. eps > 0, min_subscriptions 0 to 100
        assert out.stderr == "" or exe == "composed", out.stderr  # no node's log lines
        # nothing of it ever joined the domain
        names = {n for n, _ in probe.get_node_names_and_namespaces()}
        assert not names & {"plant", "controller", "ocean", "recorder", "viz"}, names
    finally:
        probe.destroy_node()


@pytest.mark.parametrize(("exe", "args", "words"), [
    ("plant", ["-p", "m1:=abc"], "parameter 'm1' takes a float, got 'abc' (a string)"),
    ("ocean", ["-p", "min_subscriptions:=-1"],
     "parameter 'min_subscriptions' = -1: out of range (min 0, max 100)"),
    ("controller", ["-p", "K_D:=80.0"], "parameter 'K_D' takes a float array"),
    ("controller", ["-p", "K_D:=[80.0]"], "K_D must be 2 finite numbers, got [80.0]"),
    ("controller", ["-p", "eps:=-1.0"], "parameter 'eps' = -1.0: out of range (min 0.0)"),
    ("recorder", ["-p", "take_period_s:=abc"], "parameter 'take_period_s' takes a float"),
    ("recorder", ["-p", "bag_path:=''"], "parameter 'bag_path' must be a non-empty path"),
    ("composed", ["-p", "plant:steps:=-3"], "composed: plant: bad parameter"),
    ("plant", ["-p", "steps:="], "plant: bad ROS arguments: Couldn't parse parameter"),
    ("composed", ["--params-file", "/no/such.yaml"], "composed: bad ROS arguments"),
    ("viz", ["-p", "rate:=0.0"], "parameter 'rate' = 0.0: out of range (min 0.1, max 1000"),
], ids=["plant-type", "ocean-range", "controller-scalar-array", "controller-length",
        "controller-eps", "recorder-type", "recorder-bag", "composed", "plant-rcl-args",
        "composed-rcl-args", "viz-range"])
def test_a_bad_start_up_parameter_is_one_line_and_exit_2(exe, args, words, ros_env):
    out = subprocess.run([*command(exe), "--ros-args", *args], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stderr, out.stderr
    lines = out.stderr.strip().splitlines()
    if "bad ROS arguments" in words:  # rcl says first that it could not parse them
        lines = [line for line in lines if "Failed to parse global arguments" not in line]
    assert len(lines) == 1 and words in lines[0], out.stderr


def test_a_controller_alone_reads_joint_states_from_the_start(launch, context):
    from rclpy.node import Node

    proc = launch("controller")
    probe = Node("topic_probe", context=context)
    try:
        deadline = time.monotonic() + 30.0
        while probe.count_subscribers(topics.JOINT_STATES) < 1:
            assert proc.poll() is None, "the controller exited"
            assert time.monotonic() < deadline, "no /joint_states reader within 30 s"
            time.sleep(0.05)
    finally:
        probe.destroy_node()
