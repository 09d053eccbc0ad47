"""What the tests check a process run with, beside the package's harness (uw_arm_sim.harness).

:func:`assert_bag_is_reference` holds a bag to the one-process run
(:func:`uw_arm_sim.harness.lockstep.reference`); :func:`spin_until` spins a node in the
test's own process until a condition holds.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim.bag import bagio


def spin_until(executor: Any, condition: Callable[[], bool], deadline_s: float = 20.0) -> None:
    """Spin ``executor`` until ``condition()`` holds; fail at the deadline (s)."""
    deadline = time.monotonic() + deadline_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met before the deadline"
        executor.spin_once(timeout_sec=0.01)


#: bag_arrays key -> simulate key
REFERENCE_KEYS = {"q": "q", "dq": "dq", "effort": "effort", "commands": "tau",
                  "estimates": "a_hat", "actual": "actual", "qd": "qd", "dqd": "dqd",
                  "hydro_points": "points", "current": "current", "wave": "wave"}


def assert_bag_is_reference(bag: Path, ref: dict[str, np.ndarray], steps: int | None = None,
                            atol: float = 1e-12) -> None:
    """The bag holds steps 0..steps of every graph topic (all N+1 if None) equal to ``ref``."""
    run = bagio.bag_arrays(bag)
    n = len(ref["t"]) if steps is None else steps + 1
    # t is an integer ns over 1e9 on both sides (the stamp; (k dt_ns) / 1e9): one division
    # of the same integer, exact on any machine.
    assert_array_equal(run["t"][:n], ref["t"][:n])
    for key, ref_key in REFERENCE_KEYS.items():
        assert len(run[key]) >= n, f"{key}: {len(run[key])} rows, expected {n}"
        assert_allclose(run[key][:n], ref[ref_key][:n], rtol=0, atol=atol, err_msg=key)
