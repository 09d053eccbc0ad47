"""Real-time timing and live parameter changes on the running graph (issue: ROS tooling)."""
from __future__ import annotations

import re
import signal
import subprocess

import numpy as np
import pytest
from rclpy.parameter import Parameter

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.harness.processes import interrupt, signal_group
from uw_arm_sim.plant.node import EXIT_DONE

pytestmark = pytest.mark.process

BRAKE_GAIN = 20.0


def test_realtime_plant_holds_the_last_command_and_brakes_on_a_stale_one(launch, probe,
                                                                         tmp_path):
    bag = tmp_path / "bag"
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    # The baseline law: what is tested is the plant's hold and brake, and a lagging
    # controller (a loaded machine) delays the robust term's high gain rho / eps into
    # chatter that can pass max_joint_speed before the kill.
    # min_subscriptions 2: the peers answer once the recorder reads their answers too (a
    # reader matched after the first command would miss it: the topics are volatile).
    ocean = launch("ocean", "-p", "ocean:min_subscriptions:=2")
    controller = launch("controller", "-p", "controller:mode:=baseline",
                        "-p", "controller:min_subscriptions:=2")
    # A tenth of real time, 10 ms of wall time a step: what four Python processes on two
    # cores keep up with even when loaded (benchmarks/realtime.py measures 1 kHz).
    plant = launch("plant", "-p", "plant:timing:=realtime", "-p", "plant:steps:=600",
                   "-p", "plant:real_time_factor:=0.1", "-p", "plant:min_subscriptions:=2",
                   "-p", "plant:max_command_age:=10", stderr=subprocess.PIPE, text=True)
    probe.spin_until(lambda: probe.latest_ns >= 200_000_000)
    controller.kill()
    _, log = plant.communicate(timeout=60)
    assert plant.returncode == EXIT_DONE, log
    assert "lateness p50" in log and "late steps" in log
    assert interrupt(ocean, recorder) == [0, 0]

    run = bagio.bag_arrays(bag)
    assert len(run["t"]) == 601
    commands = run["commands"]
    # Every applied torque is one the controller sent (held, ros2_control style),
    # the zero of the start, or the brake once the commands went stale. Compared exactly:
    # applied torques are the sent float64s copied through, and the brake is the plant's
    # one multiplication -brake_gain dq of the dq it published, correctly rounded anywhere.
    sent = {tuple(c) for c in commands}
    brake = -BRAKE_GAIN * run["dq"][:-1]
    applied = run["effort"][1:]
    kinds = [tuple(e) in sent or not e.any() or np.array_equal(e, b)
             for e, b in zip(applied, brake, strict=True)]
    assert all(kinds)
    braked = np.flatnonzero(np.all(applied == brake, axis=1) & np.any(brake != 0, axis=1))
    assert len(commands) < 601  # the controller died before the end
    # The last run of braked steps starts after the kill and lasts to the end. A brake
    # before it is the same rule meeting a command late on a loaded machine (seen in
    # CI); the commands that came after it were applied again (``kinds`` above).
    breaks = np.flatnonzero(np.diff(braked) != 1)
    last_run = braked[breaks[-1] + 1:] if breaks.size else braked
    assert last_run.size > 10 and last_run[-1] == len(applied) - 1
    assert run["t"][1 + last_run[0]] >= 0.2
    # Before it, the last command was held (max_command_age: for ten steps).
    held = applied[last_run[0] - 2:last_run[0]]
    assert tuple(held[-1]) in sent and np.array_equal(held[0], held[-1])
    # The controller's stampless topics are logged at the state each message answered
    # (the stamp of the desired state sent with it), answered or skipped states alike;
    # one more command than desired states is one the kill cut off from its desired.
    recorded = bagio.read_bag(bag)
    answered = [t for t, _ in recorded[topics.DESIRED_JOINT_STATES]]
    for topic in (topics.EFFORT_COMMANDS, topics.ESTIMATES):
        logged = [t for t, _ in recorded[topic]]
        assert len(logged) - len(answered) in (0, 1) and logged[:len(answered)] == answered


def test_a_controller_that_stops_answering_at_1khz_puts_the_plant_under_the_brake_counted(
        launch, probe, tmp_path):
    """Real time at 1 kHz: the controller is stopped (SIGSTOP) for 0.4 s mid-run and goes
    on. Its commands are not held past max_command_age (2 steps): the plant brakes,
    counts each braked step (the bag's effort shows the same steps), does not diverge,
    and the recorder loses nothing. The baseline law, as above: with no options on a
    loaded machine nearly every step can be braked, and the adaptive law, adapting on
    the errors the brake leaves, has then sent a command that threw a joint past
    max_joint_speed (docs/realtime.md)."""
    bag = tmp_path / "bag"
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    ocean = launch("ocean", "-p", "ocean:min_subscriptions:=2")
    controller = launch("controller", "-p", "controller:mode:=baseline",
                        "-p", "controller:min_subscriptions:=2")
    plant = launch("plant", "-p", "plant:timing:=realtime", "-p", "plant:steps:=3000",
                   "-p", "plant:min_subscriptions:=2", stderr=subprocess.PIPE, text=True)
    # Four processes start (each loads its compiled kernels) before step 0: on a loaded
    # machine that alone has taken a minute.
    probe.spin_until(lambda: probe.latest_ns >= 1_000_000_000, deadline_s=180.0)
    signal_group(controller, signal.SIGSTOP)
    stopped_at = probe.latest_ns
    probe.spin_until(lambda: probe.latest_ns >= stopped_at + 400_000_000)
    signal_group(controller, signal.SIGCONT)
    _, log = plant.communicate(timeout=120)
    assert plant.returncode == EXIT_DONE, log  # 4 had it diverged
    assert interrupt(ocean, controller, recorder) == [0, 0, 0]
    (safe,) = re.findall(r"commands: (\d+) steps under the safe action", log)

    run = bagio.bag_arrays(bag)
    assert len(run["t"]) == 3001  # every state recorded
    braked = np.all(run["effort"][1:] == -BRAKE_GAIN * run["dq"][:-1], axis=1)
    assert int(safe) == np.count_nonzero(braked)
    # The stop is one run of braked steps (the plant takes fewer steps than the 400 ms's
    # slots when it is itself late, so only a part of them is asked for).
    runs = np.split(np.flatnonzero(braked), np.flatnonzero(np.diff(np.flatnonzero(braked)) != 1)
                    + 1)
    assert max(len(r) for r in runs) >= 100
    # Bounded: every recorded joint speed within the plant's max_joint_speed (20 rad/s).
    assert np.all(np.isfinite(run["q"])) and np.max(np.abs(run["dq"])) <= 20.0


def test_live_parameter_change_takes_effect_next_step_and_is_recorded(launch, probe,
                                                                      tmp_path):
    bag = tmp_path / "bag"
    recorder = launch("recorder", "-p", f"recorder:bag_path:={bag}", params=None)
    ocean = launch("ocean", "-p", "ocean:min_subscriptions:=2")
    controller = launch("controller", "-p", "controller:min_subscriptions:=2")
    # Up to 20,000 steps: the changes below (each a service call from the probe) must land
    # before the end, however loaded the machine; the run is stopped 0.2 s of sim time
    # after the last of them.
    plant = launch("plant", "-p", "plant:steps:=20000", "-p", "plant:min_subscriptions:=2")
    probe.spin_until(lambda: probe.latest_ns >= 1_000_000_000)
    (refused,) = probe.set_parameters("ocean", [Parameter("wave_length", value=-1.0)])
    assert not refused.successful and "wave_length" in refused.reason
    (accepted,) = probe.set_parameters("ocean", [Parameter("current", value=[0.0, 1.0, 0.0])])
    assert accepted.successful
    (gains,) = probe.set_parameters("controller", [Parameter("K_D", value=[80.0, 80.0])])
    assert gains.successful
    changed_ns = probe.latest_ns
    probe.spin_until(lambda: probe.latest_ns >= changed_ns + 200_000_000)
    assert interrupt(plant) == [EXIT_DONE]  # an interrupted plant ends its run cleanly
    assert interrupt(ocean, controller, recorder) == [0, 0, 0]

    run = bagio.bag_arrays(bag)
    current = run["current"][:, 0, :]
    old, new = np.array([0.5, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    switch = int(np.argmax(np.all(current == new, axis=1)))
    assert switch > 1000
    assert np.all(current[:switch] == old) and np.all(current[switch:] == new)

    recorded = bagio.read_bag(bag).get(topics.PARAMETER_EVENTS, [])
    events = [msg for _, msg in recorded if msg.node == "/ocean" and msg.changed_parameters]
    assert len(events) == 1, [(m.node, [p.name for p in m.changed_parameters]) for _, m in
                              recorded]
    (event,) = events
    assert [p.name for p in event.changed_parameters] == ["current"]
    assert list(event.changed_parameters[0].value.double_array_value) == [0.0, 1.0, 0.0]
    # In sim time: the change is stamped within a step of where the data switches.
    event_ns = convert.ns_from_stamp(event.stamp)
    assert abs(event_ns - switch * 1_000_000) <= 2_000_000
