"""What ``uwarm sweep`` can vary, in a module of its own so that ``uwarm --help`` lists
them without importing the sweep's numerical core. ROS-free, no imports."""
from __future__ import annotations

import math

#: What a sweep can vary: name -> meaning and unit.
PARAMETERS: dict[str, str] = {
    "K": "position gain K of every joint, 1/s",
    "K_D": "damping gain K_D of every joint, N m s/rad",
    "Gamma_scale": "factor on the adaptation gains Gamma (an arm's gamma_*)",
    "current_speed": "current speed |u_c|, m/s",
    "current_direction": "current direction from +x about z, rad",
    "wave_amplitude": "wave amplitude xi_a, m",
    "wave_length": "wave length L_w, m",
    "added_mass_scale": "factor on the true added mass and inertia of every link",
    "drag_scale": "factor on the true drag coefficient b of every link",
}

#: Ranges for a Monte Carlo over everything (the benchmark's batch); the waves stay
#: unbroken (height 2 xi_a <= L_w / 7 and <= 0.78 h in the paper's 5 m).
DEFAULT_RANGES: dict[str, tuple[float, float]] = {
    "K": (5.0, 20.0),
    "K_D": (20.0, 100.0),
    "Gamma_scale": (0.25, 4.0),
    "current_speed": (0.0, 1.0),
    "current_direction": (-math.pi, math.pi),
    "wave_amplitude": (0.0, 0.7),
    "wave_length": (10.0, 40.0),
    "added_mass_scale": (0.5, 1.5),
    "drag_scale": (0.5, 2.0),
}
