"""The real-time plant's rule for a late command (uw_arm_sim.plant.staleness): a command
older than the law's delay margin is not applied; the steps are counted by what they
applied."""
from __future__ import annotations

import numpy as np
import pytest

from uw_arm_sim.experiment.delay_margin import delay_margin, delayed_radius
from uw_arm_sim.experiment.scenario import Scenario
from uw_arm_sim.plant.staleness import MAX_COMMAND_AGE, AgeCounts, Answers, is_fresh
from uw_arm_sim.plant.supervision import SupervisionParams


def test_the_default_bound_is_the_paper_loops_delay_margin():
    """Derived, not chosen: the most steps late every command may be with the linearized
    paper loop stable at every step of its reference run (one more is not)."""
    assert delay_margin(Scenario(), most=MAX_COMMAND_AGE + 1) == MAX_COMMAND_AGE
    assert SupervisionParams().max_command_age == MAX_COMMAND_AGE


def test_the_radius_of_a_scalar_delayed_loop():
    """x+ = a x + g x_{k-d}: undelayed, the radius is |a + g|; the integrator a = 1 with
    g = -0.3 is stable up to 4 steps late and unstable from 5 on (its roots cross the
    unit circle once, between them)."""
    assert delayed_radius(np.array([[0.9]]), np.array([[0.05]]), 0) == pytest.approx(0.95)
    assert delayed_radius(np.array([[1.0]]), np.array([[-2.5]]), 0) == pytest.approx(1.5)
    radii = [delayed_radius(np.array([[1.0]]), np.array([[-0.3]]), d) for d in range(12)]
    assert all(r < 1.0 for r in radii[:5]) and all(r > 1.0 for r in radii[5:])


@pytest.mark.parametrize("max_age", [0, 2, 7])
def test_fresh_exactly_up_to_the_bound(max_age):
    rng = np.random.default_rng(3)
    for _ in range(500):
        k = int(rng.integers(0, 10_000))
        j = int(rng.integers(max(0, k - 3 * max_age - 3), k + 1))
        assert is_fresh(k, j, max_age) == (k - j <= max_age)
    with pytest.raises(ValueError, match="not yet published"):
        is_fresh(5, 6, max_age)


def test_the_nth_command_pairs_with_the_nth_stamp_in_any_arrival_order():
    """Commands and desired states come on two topics, each in order, interleaved
    anyhow: the newest pair is always a command with the state it answered, and once
    all are in it is the last answer."""
    rng = np.random.default_rng(7)
    answered = np.cumsum(rng.integers(1, 4, size=60))  # a late controller skips states
    taus = [np.array([float(j), -float(j)]) for j in answered]
    for _ in range(50):
        order = rng.permutation([0] * len(taus) + [1] * len(taus))
        answers = Answers()
        commands = stamps = 0
        for kind in order:
            if kind == 0:
                answers.command(taus[commands])
                commands += 1
            else:
                answers.state_answered(int(answered[stamps]))
                stamps += 1
            paired = min(commands, stamps)
            if paired == 0:
                assert answers.newest is None
            else:
                tau, j = answers.newest
                assert j == answered[paired - 1] and tau[0] == j
        assert answers.newest[1] == answered[-1]


def test_a_late_stamp_of_an_older_answer_does_not_replace_a_newer_one():
    answers = Answers()
    answers.command(np.array([1.0]))
    answers.state_answered(10)
    answers.command(np.array([2.0]))
    answers.state_answered(9)  # out of order: a controller restarted on an older state
    assert answers.newest[1] == 10 and answers.newest[0][0] == 1.0


def test_counts_cover_every_step_and_stale_steps_take_the_safe_action():
    """With a controller answering at random delays, each step is counted once: fresh
    (its own state), held (1..max_age old) or safe (none, or older); applied exactly
    when fresh or held."""
    rng = np.random.default_rng(11)
    counts = AgeCounts(max_age=2)
    assert not counts.record(0, None)  # no command yet: the safe action
    newest = None
    expected = {"fresh": 0, "held": 0, "safe": 1}
    for k in range(1, 2000):
        if rng.random() < 0.6:  # an answer came, for a state up to 5 steps back
            newest = (np.zeros(2), max(0, k - int(rng.integers(0, 6))))
        age = k - newest[1] if newest is not None else None
        kind = "safe" if age is None or age > 2 else "fresh" if age == 0 else "held"
        expected[kind] += 1
        assert counts.record(k, newest) == (kind != "safe")
    assert (counts.fresh, counts.held, counts.safe) == tuple(expected.values())
    assert counts.fresh + counts.held + counts.safe == 2000
    assert f"{counts.safe} steps under the safe action" in counts.report()


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_a_bound_that_is_no_whole_number_of_steps_is_refused(bad):
    with pytest.raises(ValueError, match="max_command_age"):
        SupervisionParams(max_command_age=bad)
