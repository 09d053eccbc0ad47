"""The real-time plant's schedule (uw_arm_sim.plant.pacing, the plant node's tick):
an overrun skips the slots it missed instead of bursting through them."""
from __future__ import annotations

import types

import numpy as np
import pytest
from graph_harness import spin_until
from numpy.testing import assert_array_equal
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.config import RunParams
from uw_arm_sim.plant import node as plant_node
from uw_arm_sim.plant.pacing import Pacer
from uw_ocean_env.node import OceanNode

PERIOD = 1e-3


def test_on_time_steps_are_not_late_and_skip_nothing():
    pacer = Pacer(PERIOD, start=10.0)
    for k in range(1, 101):
        assert pacer.record(k, 10.0 + k * PERIOD + 0.2 * PERIOD) == pytest.approx(0.2 * PERIOD)
    s = pacer.summary()
    assert (s["steps"], s["late"], s["missed"], s["late_or_missed_pct"]) == (100, 0, 0, 0.0)
    assert s["p99_ms"] == pytest.approx(0.2, abs=1e-9)


@pytest.mark.parametrize(("stall", "missed", "late", "late_or_missed_pct"), [
    (1.0, 1, 0, 100 / 3), (2.5, 2, 1, 75.0), (50.3, 50, 1, 100 * 51 / 52)])
def test_an_overrun_skips_the_missed_slots_and_the_next_step_is_due_within_a_period(
        stall, missed, late, late_or_missed_pct):
    """A step that begins ``stall`` periods late is late (beyond one period); the whole
    slots it missed are skipped, so the next deadline is after now and at most a period
    away. Two steps taken and the slots skipped: the shares are of those slots."""
    pacer = Pacer(PERIOD, start=0.0)
    now = 5 * PERIOD + stall * PERIOD
    assert pacer.record(5, now) == pytest.approx(stall * PERIOD)
    assert pacer.missed == missed
    assert now < pacer.deadline(6) <= now + PERIOD + 1e-12
    # The next step on time against the new schedule is not late.
    assert pacer.record(6, pacer.deadline(6)) == 0.0
    s = pacer.summary()
    assert (s["steps"], s["late"], s["missed"]) == (2, late, missed)
    assert s["late_or_missed_pct"] == pytest.approx(late_or_missed_pct)


class FakeWall:
    """time.monotonic for the plant node: moved by the test, not by the machine."""

    def __init__(self) -> None:
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now


def test_a_stalled_realtime_plant_takes_one_step_with_the_fresh_command(context,
                                                                          monkeypatch):
    """The plant stalls 50.3 periods: it takes one step, not a burst of 51 that would
    each apply the same old command; the command answering the last state is not stale
    (its age counts slots taken, not wall time). With every answer in before its slot,
    the real-time run equals the lockstep reference bit for bit, across the stall."""
    wall = FakeWall()
    monkeypatch.setattr(plant_node, "time", types.SimpleNamespace(monotonic=wall.monotonic))
    steps, stall_at = 40, 20
    plant = plant_node.PlantNode(context=context, parameter_overrides=[
        Parameter("steps", value=steps), Parameter("timing", value="realtime")])
    controller = ControllerNode(context=context)
    peers = (OceanNode(context=context), controller)
    executor = SingleThreadedExecutor(context=context)
    for node in (plant, *peers):
        executor.add_node(node)

    def answered(k: int) -> bool:
        """The controller (its command and the desired state that says which state it
        answered) and both ocean topics have answered step k (step 0's answers are taken
        in lockstep, before the schedule starts)."""
        return plant.commands_since_loss == k and all(
            n == k + 1 for n in plant.ocean_answers.values()) and (
            plant.answers.newest is not None and plant.answers.newest[1] == k)

    try:
        # The schedule starts once step 0 is answered: step 1 is taken then.
        spin_until(executor, lambda: (plant.tick(), plant.pacer is not None)[1])
        assert plant.k == 1
        taken = []
        for k in range(1, steps):
            spin_until(executor, lambda k=k: answered(k))
            # Just past step k + 1's deadline; 50.3 periods past it at the stall.
            wall.now = plant.pacer.deadline(plant.k + 1) + (
                50.3 * PERIOD if k == stall_at else 1e-6)
            before = plant.k
            plant.tick()
            assert plant.tick() > 0.0  # the next step is not due yet: no catch-up
            taken.append(plant.k - before)
        wall.now = plant.pacer.deadline(plant.k + 1) + 1e-6
        plant.tick()  # the slot after the last step ends the run
        assert plant.done and plant.exit_status == plant_node.EXIT_DONE
    finally:
        executor.shutdown()
        for node in (plant, *peers):
            node.destroy_node()

    assert taken == [1] * (steps - 1)
    assert plant.pacer.missed == 50
    assert plant.pacer.summary()["late"] == 1
    # Bits held equal: the reference steps the arm by the plant's own compiled step (not
    # numpy's, whose 2x2 solve rounds as the loaded LAPACK kernel does: test_paper_one_arm),
    # so both sides make the same IEEE operations in the same order on the same inputs, and
    # any command applied at another step than the lockstep run's changes the bits.
    monkeypatch.setattr(paper_arm, "step",
                        lambda x, tau, u, dt, arm: plant.model.step(x, tau, u, dt))
    ref = simulate(Scenario(run=RunParams(steps=steps), controller=controller.params))
    assert_array_equal(plant.x, np.concatenate((ref["q"][-1], ref["dq"][-1])))
