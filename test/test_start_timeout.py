"""Step 0 has its own wait (start_timeout) for its answers; every later step has
peer_timeout. The plant's wall clock is the test's (FakeWall), so no wait is timed."""
from __future__ import annotations

import types

import pytest
from rcl_interfaces.msg import Log
from rclpy.parameter import Parameter
from test_bad_input import send_good_step, started_plant
from test_pacing import FakeWall

from uw_arm_sim.graph import topics
from uw_arm_sim.plant import node as plant_node
from uw_arm_sim.plant.supervision import SupervisionParams

START_TIMEOUT = 5.0
PEER_TIMEOUT = 0.5
INPUTS = (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY)


@pytest.fixture
def wall(monkeypatch) -> FakeWall:
    wall = FakeWall()
    monkeypatch.setattr(plant_node, "time", types.SimpleNamespace(monotonic=wall.monotonic))
    return wall


@pytest.fixture
def harness(context, wall):
    h = started_plant(context, Parameter("start_timeout", value=START_TIMEOUT),
                      Parameter("peer_timeout", value=PEER_TIMEOUT))
    yield h
    h.close()


def loss_errors(h) -> list[str]:
    return [m.msg for m in h.logs if m.level >= Log.ERROR and "within" in m.msg]


@pytest.mark.parametrize(("step", "timeout"), [(0, START_TIMEOUT), (1, PEER_TIMEOUT)],
                         ids=["step-0-waits-start_timeout", "step-1-waits-peer_timeout"])
def test_the_plant_waits_the_steps_own_timeout(harness, wall, step, timeout):
    """Step 0 is given START_TIMEOUT, ten times PEER_TIMEOUT; step 1 PEER_TIMEOUT."""
    h, plant = harness, harness.node
    if step == 1:
        send_good_step(h)
        h.spin_until(lambda: plant.k == 1)
    assert plant.k == step and plant.pacer is None
    wall.now += timeout - 0.01
    plant.tick()
    assert plant.pacer is None and not plant.lost
    wall.now += 0.02
    plant.tick()
    assert plant.lost == set(INPUTS) and plant.pacer is not None
    h.spin_until(lambda: loss_errors(h))
    (error,) = loss_errors(h)
    assert f"for step {step} within {timeout} s" in error, error


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_start_timeout_must_be_finite_and_positive(bad):
    with pytest.raises(ValueError, match="start_timeout must be finite and positive"):
        SupervisionParams(start_timeout=bad)
