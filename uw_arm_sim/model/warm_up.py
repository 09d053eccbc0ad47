"""Every compiled kernel compiled (or loaded from numba's cache) at once.

test.sh runs :func:`every_kernel` before the tests, so that no test (nor two processes
at once) waits for the compiler. Beside the kernel modules, not in one of them, so that
neither imports the other.
"""
from __future__ import annotations

import time

from uw_arm_sim.model import kernels, paper_kernels


def every_kernel() -> float:
    """The n-link kernels (kernels.warm_up) and the paper arm's (paper_kernels.warm_up);
    seconds taken."""
    start = time.perf_counter()
    kernels.warm_up()
    paper_kernels.warm_up()
    return time.perf_counter() - start
