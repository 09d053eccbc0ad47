"""A dead peer is noticed and the arm made safe; divergence is caught (issue: faults).

The real executables run as processes; a peer is SIGKILLed mid-run, while an
in-process probe watches /clock. The recording is checked afterwards.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.processes import interrupt
from uw_arm_sim.plant.node import EXIT_DIVERGED, EXIT_DONE, EXIT_PEER_LOST

pytestmark = pytest.mark.process

BRAKE_GAIN = 20.0  # SupervisionParams' default
KILL_AT_NS = 300_000_000  # sim time at which the peer dies
#: rad/s: |dq| the current's drag leaves on a braked arm (measured: about 0.004)
CREEP = 0.02


def doctor_ok(bag: Path) -> bool:
    (mcap_file,) = bag.glob("*.mcap")
    cli = Path(sys.prefix) / "bin" / "pymcap-cli"
    return subprocess.run([cli, "doctor", mcap_file], capture_output=True).returncode == 0


def start_graph(launch, bag: Path, *plant_args: str):
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    # min_subscriptions 2: each answers once the recorder reads all its answers too.
    ocean = launch("ocean", "-p", "ocean:min_subscriptions:=2")
    controller = launch("controller", "-p", "controller:min_subscriptions:=2")
    plant = launch("plant", "-p", "plant:min_subscriptions:=2", "-p", "plant:steps:=20000",
                   "-p", "plant:peer_timeout:=2.0", *plant_args,
                   stderr=subprocess.PIPE, text=True)
    return recorder, ocean, controller, plant


def braked_steps(run: dict) -> np.ndarray:
    """Steps k >= 1 whose effort is the brake on the velocity of step k - 1."""
    brake = -BRAKE_GAIN * run["dq"][:-1]
    return 1 + np.flatnonzero(np.all(np.abs(run["effort"][1:] - brake) < 1e-12, axis=1))


@pytest.mark.parametrize("victim", ["controller", "ocean"])
def test_dead_peer_gets_the_brake_and_a_clean_stop(launch, probe, tmp_path, victim):
    bag = tmp_path / "bag"
    recorder, ocean, controller, plant = start_graph(
        launch, bag, "-p", "plant:on_peer_loss:=stop", "-p", "plant:safe_duration:=0.2")
    probe.spin_until(lambda: probe.latest_ns >= KILL_AT_NS)
    dead = controller if victim == "controller" else ocean
    dead.kill()
    _, log = plant.communicate(timeout=30)
    assert plant.returncode == EXIT_PEER_LOST
    missing = topics.EFFORT_COMMANDS if victim == "controller" else topics.OCEAN_CURRENT
    assert f"no {missing}" in log or f"no {topics.OCEAN_WAVE_VELOCITY}" in log
    assert "applying brake at 1x real time" in log
    live = [p for p in (ocean, controller) if p is not dead]
    assert interrupt(*live, recorder) == [0, 0]

    assert doctor_ok(bag)
    run = bagio.bag_arrays(bag)
    n = len(run["t"])
    braked = braked_steps(run)
    # The last 200 steps (safe_duration 0.2 s) ran under the brake, and the run stopped.
    assert braked.size >= 200 and braked[-1] == n - 1
    assert np.array_equal(braked[-200:], np.arange(n - 200, n))
    assert run["t"][n - 201] >= KILL_AT_NS / 1e9
    # The brake took speed out: the joints trade speed (one sped up from 0.003 to 0.008
    # rad/s in one run), so the check is on |dq|; and an arm the kill found nearly still
    # is pushed by the current's drag to a creep, which the brake keeps under CREEP.
    speed = np.linalg.norm(run["dq"], axis=1)
    assert speed[-1] <= max(speed[n - 201], CREEP), (speed[n - 201], speed[-1])


def test_dead_controller_replaced_and_the_run_resumes(launch, probe, tmp_path):
    bag = tmp_path / "bag"
    # Under the brake the plant steps at a tenth of real time (10 ms a step): 10,000 steps
    # leave the new controller at least 30 s to start however late the kill lands (a
    # loaded machine has taken 13 s; lockstep runs ~1,000 steps a second before it). Past
    # the limit of 20 rad/s a fresh controller far from its trajectory could be stopped
    # as diverging.
    steps = 10000
    recorder, ocean, controller, plant = start_graph(
        launch, bag, "-p", "plant:on_peer_loss:=resume", "-p", f"plant:steps:={steps}",
        "-p", "plant:real_time_factor:=0.1", "-p", "plant:max_joint_speed:=1000.0")
    probe.spin_until(lambda: probe.latest_ns >= KILL_AT_NS)
    controller.kill()
    killed_at = probe.latest_ns
    probe.spin_until(lambda: probe.latest_ns >= killed_at + 100_000_000)
    # The baseline law: an adaptive one would integrate the large s of the braked arm
    # into estimates whose torques pass the plant's limit, and the run would keep braking.
    # With min_subscriptions 2 its first answer reaches the recorder on all three topics
    # (else the bag could miss a command but not its desired state, and pair the rest
    # one answer off).
    replacement = launch("controller", "-p", "controller:mode:=baseline",
                         "-p", "controller:min_subscriptions:=2")
    _, log = plant.communicate(timeout=180)
    assert plant.returncode == EXIT_DONE, log
    assert "peers back" in log, log
    assert interrupt(ocean, replacement, recorder) == [0, 0, 0]

    run = bagio.bag_arrays(bag)
    assert len(run["t"]) == steps + 1
    braked = braked_steps(run)
    assert braked.size >= 20  # until the new controller answered 10 steps, and 10 more
    # Each controller answered the states it was sent in order: the new one began at the
    # plant's newest state. A late reader used to be sent the plant's history first
    # (qos.peer_qos), some 2,000 old steps, and answered them while the arm braked.
    answered = np.rint(run["t_desired"] / 1e-3).astype(np.int64)
    assert np.all(np.diff(answered) > 0), log
    old_last = np.flatnonzero(answered < braked[0])[-1]
    first_new = answered[old_last + 1]
    assert first_new > braked[0], log
    # Once the new controller is heard, lockstep follows within its 10 answers, the 10
    # settling steps and the answers in flight (measured: 20-30 steps).
    assert braked[-1] - first_new < 200, log
    after = np.arange(braked[-1] + 1, steps + 1)
    assert after.size > 200, log  # and lockstep control again afterwards
    commanded = run["effort"][after]
    assert not np.allclose(commanded, -BRAKE_GAIN * run["dq"][after - 1], atol=1e-9)
    assert np.all(np.isfinite(run["q"])) and np.all(np.isfinite(run["dq"]))
    # Both controllers' commands are logged at states they answered (their desired
    # states' stamps), not at the count of commands so far, which the new controller's
    # late start would put thousands of steps early. (A kill between a command and its
    # desired state leaves one command more, and pairs the rest one answer early.)
    recorded = bagio.read_bag(bag)
    answered_ns = {t for t, _ in recorded[topics.DESIRED_JOINT_STATES]}
    for topic in (topics.EFFORT_COMMANDS, topics.ESTIMATES):
        logged = [t for t, _ in recorded[topic]]
        assert len(logged) - len(answered_ns) in (0, 1), topic
        assert set(logged) <= answered_ns, topic


def test_divergence_stops_the_run_with_the_step_and_a_closed_bag(launch, tmp_path):
    bag = tmp_path / "bag"
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    ocean = launch("ocean")
    # The paper's trajectory asks for 2.5 rad/s at joint 2: beyond a 1 rad/s limit.
    controller = launch("controller")
    plant = launch("plant", "-p", "plant:min_subscriptions:=2",
                   "-p", "plant:max_joint_speed:=1.0", stderr=subprocess.PIPE, text=True)
    _, log = plant.communicate(timeout=60)
    assert plant.returncode == EXIT_DIVERGED
    assert "diverged in the step from" in log and "beyond max_joint_speed" in log
    assert interrupt(ocean, controller, recorder) == [0, 0, 0]
    assert doctor_ok(bag)
    run = bagio.bag_arrays(bag)
    assert np.all(np.abs(run["dq"]) <= 1.0)
    assert_allclose(run["t"], np.arange(len(run["t"])) * 1e-3, rtol=0, atol=1e-12)
    assert len(run["t"]) < 3001
