"""Re-simulation: a recording's inputs played into a fresh plant reproduce its joint states.

The graph (ocean, controller, plant, recorder as processes) records a run; then the
real ``plant`` executable, alone, gets the recorded /arm/effort_commands,
/ocean/current and /ocean/wave_velocity from the player and must publish the
recorded /joint_states bit for bit: the plant's step depends on nothing else.
"""

from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.bag.playback import BagPlayback
from uw_arm_sim.bag.player import Player
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.qos import graph_qos
from uw_arm_sim.harness.lockstep import PARAMS, run_graph
from uw_arm_sim.harness.processes import Processes

pytestmark = pytest.mark.process

STEPS = 300
INPUTS = [topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY]


def record_run(bag: Path, env: dict[str, str]) -> None:
    """One lockstep run of STEPS steps through the four executables."""
    run_graph(bag, "adaptive_robust", env, STEPS)


class Resim:
    """A probe taking the plant's /joint_states, a player of the bag's inputs, the plant."""

    def __init__(self, bag: Path, context, env: dict[str, str],
                 points_reader: bool = True) -> None:
        self.bag, self.env = bag, env
        self.recorded = bagio.bag_arrays(bag)
        self.steps = len(self.recorded["commands"]) - 1  # the plant's `steps` must match
        self.probe = Node("probe", context=context)
        self.joints: list[JointState] = []
        self.probe.create_subscription(JointState, topics.JOINT_STATES, self.joints.append,
                                       graph_qos())
        if points_reader:
            self.read_points()
        self.playback = BagPlayback(bag, INPUTS)
        self.player = Player(self.playback, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.probe)
        self.processes = Processes(env)
        self.plant: subprocess.Popen | None = None

    def read_points(self) -> None:
        """The plant starts once its outputs have a reader and its inputs a publisher."""
        self.probe.create_subscription(Float64MultiArray, topics.HYDRO_POINTS, lambda m: None,
                                       graph_qos())

    def start_plant(self) -> None:
        self.plant = self.processes.start(
            "plant", "--ros-args", "--params-file", PARAMS,
            "-p", f"plant:steps:={self.steps}", "-p", "plant:input_mode:=queue",
            # A burst (rate 1000) may lose samples on the way that the player's writer
            # repairs only at its next heartbeat (up to ~3 s with Fast DDS's defaults):
            # longer than the default peer_timeout (2 s). Measured: 2 of 4 runs at 2 s,
            # 0 of 3 at 10 s.
            "-p", "plant:peer_timeout:=10.0")

    def spin_until(self, condition, deadline_s: float) -> None:
        deadline = time.monotonic() + deadline_s
        while not condition():
            assert time.monotonic() < deadline, "condition not met before the deadline"
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_the_run(self) -> None:
        assert self.plant is not None
        self.spin_until(lambda: len(self.joints) >= self.steps + 1
                        and self.plant.poll() is not None, 60.0)
        assert self.plant.returncode == 0

    def close(self) -> None:
        self.processes.stop(grace=5.0)
        self.player.destroy_node()
        self.playback.close()
        self.executor.shutdown()

    def assert_bit_equal(self) -> None:
        """Bits held equal on any machine: the recording and the re-simulation are the same
        plant executable on this machine stepping by the same compiled kernel from the same
        float64 inputs (the bag's, copied through CDR unchanged), one step after another with
        no threads or reductions whose order could vary."""
        joints, recorded = self.joints, self.recorded
        assert len(joints) == self.steps + 1
        assert [convert.ns_from_stamp(m.header.stamp) for m in joints] == \
            [k * 1_000_000 for k in range(self.steps + 1)]
        assert_array_equal(np.array([m.position for m in joints]), recorded["q"])
        assert_array_equal(np.array([m.velocity for m in joints]), recorded["dq"])
        assert_array_equal(np.array([m.effort for m in joints]), recorded["effort"])


@pytest.mark.parametrize("rate", [1.0, 1000.0])
def test_replayed_inputs_reproduce_the_recorded_joint_states(tmp_path, context, ros_env, rate):
    record_run(tmp_path / "run", ros_env)
    resim = Resim(tmp_path / "run", context, ros_env)
    assert resim.steps == STEPS
    thread = None
    try:
        resim.start_plant()
        resim.player.wait_for_subscribers(30.0)
        resim.spin_until(lambda: len(resim.joints) >= 1, 30.0)  # the plant is at step 0
        # At rate 1000 every input is out within a few ms: far ahead of the plant.
        thread = threading.Thread(target=resim.player.play, args=(rate,))
        thread.start()
        resim.wait_for_the_run()
    finally:
        if thread is not None:
            thread.join()
        resim.close()
    resim.assert_bit_equal()


def test_inputs_that_all_come_before_step_0_still_reproduce_the_run(
        tmp_path, context, ros_env):
    # The topics are volatile: a re-simulation gets every input by matching the player
    # before it plays (uwarm play --wait-for-subscribers), however early it plays.
    record_run(tmp_path / "run", ros_env)
    resim = Resim(tmp_path / "run", context, ros_env, points_reader=False)
    try:
        resim.start_plant()  # it waits for a reader of /plant/hydro_points
        resim.player.wait_for_subscribers(30.0)
        assert resim.player.play(1000.0) == 3 * (STEPS + 1)  # all out before step 0
        assert resim.player.wait_for_acks(30.0)
        assert resim.joints == []
        resim.read_points()
        resim.wait_for_the_run()
    finally:
        resim.close()
    resim.assert_bit_equal()
