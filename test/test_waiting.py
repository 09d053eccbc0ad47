"""Who waits says so: uwarm play waits for its readers (and gives up with a reason), a
plant waiting to start says every few seconds what for."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_damaged_bags import write_bag

from uw_arm_sim.harness.processes import command

pytestmark = pytest.mark.process

UWARM = [str(Path(sys.prefix) / "bin" / "uwarm")]


def test_play_waits_for_a_reader_then_gives_up_naming_the_topics(tmp_path, ros_env):
    bag = write_bag(tmp_path / "run")
    started = time.monotonic()
    out = subprocess.run([*UWARM, "play", str(bag), "--wait", "4"], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    took = time.monotonic() - started
    assert out.returncode == 1, out.stderr
    assert "uwarm play: error: no reader of /clock, /joint_states, " \
        "/controller/desired_joint_states within 4 s" in out.stderr, out.stderr
    assert "--no-wait" in out.stderr and "Traceback" not in out.stderr
    assert "waiting for a reader of /clock" in out.stderr  # said while it waited
    assert 4.0 <= took < 30.0


def test_play_no_wait_plays_at_once(tmp_path, ros_env):
    bag = write_bag(tmp_path / "run")
    out = subprocess.run([*UWARM, "play", str(bag), "--no-wait", "--rate", "100"],
                         env=ros_env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "played 3000 messages" in out.stderr


def test_a_plant_waiting_to_start_says_what_for(launch, tmp_path):
    log = tmp_path / "plant.log"
    with log.open("wb") as out:
        plant = launch("plant", "-p", "plant:input_mode:=queue", stdout=out,
                       stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while "to start:" not in log.read_text():
        assert plant.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.1)
    line = next(x for x in log.read_text().splitlines() if "to start:" in x)
    assert "/joint_states has 0 of 1 readers" in line, line
    assert "/plant/hydro_points has 0 of 1 readers" in line, line
    for topic in ("/arm/effort_commands", "/ocean/current", "/ocean/wave_velocity"):
        assert f"no publisher on {topic}" in line, line
    assert "min_subscriptions" in line


def test_a_plant_answered_by_a_users_publisher_names_the_reads_it_waits_for(launch, context,
                                                                            tmp_path):
    """As `composed --without controller` beside a `ros2 topic pub` of the commands: the
    plant waits for the answering node to read /joint_states, and says so."""
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from uw_arm_sim.graph import topics
    from uw_arm_sim.graph.qos import graph_qos

    user = Node("user_commands", context=context)
    user.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS, graph_qos())
    log = tmp_path / "composed.log"
    try:
        with log.open("wb") as out:
            composed = launch([*command("composed"), "--without", "controller", "recorder"],
                              "-p", "plant:steps:=10", stdout=out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while "to start:" not in log.read_text():
            assert composed.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        line = next(x for x in log.read_text().splitlines() if "to start:" in x)
        assert "/user_commands reads no /joint_states" in line, line
        assert "no publisher on" not in line, line  # the commands' and the ocean's are there
    finally:
        user.destroy_node()
