"""The arm and the sea as math: pure numpy (scipy, YAML), no ROS, no clocks, no globals.

The paper arm (``paper_arm``), the described n-link arm (``arm``, ``dynamics``), the
linear-in-parameters structure both the plant and the law use (``linear_params``), the
sea's parameters and bounds (``sea``), arm files (``arm_files``) and the run settings
(``config``). The compiled kernels of both arms (``kernels``, ``paper_kernels``) share
the numba helpers in ``jit``; ``warm_up`` compiles them all. Imports nothing of the
project outside ``uw_arm_sim.model``.
"""
