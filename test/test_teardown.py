"""uw_arm_sim.graph.teardown: a hung teardown ends with the run's status, GIL or not."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest

from uw_arm_sim.graph import teardown

pytestmark = [pytest.mark.process,
              pytest.mark.skipif(teardown._libc_with_timers() is None,
                                 reason="needs timer_create with SIGEV_THREAD (glibc)")]

HUNG = """
import ctypes
from uw_arm_sim.graph import teardown
assert teardown.exit_after(1.0, 3)
ctypes.PyDLL(None).sleep(60)  # stuck in C holding the GIL, as destroy_node was seen
print("not reached")
"""

ENDS = """
import sys
from uw_arm_sim.graph import teardown
assert teardown.exit_after(30.0, 3)
sys.exit(0)
"""


def test_a_process_stuck_in_c_holding_the_gil_ends_with_the_status_and_its_stacks():
    started = time.monotonic()
    out = subprocess.run([sys.executable, "-c", HUNG], capture_output=True, text=True,
                         timeout=30)
    took = time.monotonic() - started
    assert out.returncode == 3, out.stderr
    assert 1.0 <= took < 20.0  # the deadline, plus a loaded machine's start-up
    assert "not reached" not in out.stdout
    assert "Timeout" in out.stderr and "<module>" in out.stderr  # where it was stuck


def test_a_process_that_ends_before_the_deadline_keeps_its_own_status():
    out = subprocess.run([sys.executable, "-c", ENDS], capture_output=True, text=True,
                         timeout=30)
    assert out.returncode == 0 and "Timeout" not in out.stderr
