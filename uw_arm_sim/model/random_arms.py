"""Seeded random serial arms under the sea (issue 12.1's arms): the default gains' test set.

Pure numpy. Used by test/test_default_gains.py and benchmarks/tracking.py.
"""
from __future__ import annotations

import numpy as np

from uw_arm_sim.model import arm

#: How many the acceptance runs and the benchmark take, seeds 0 to ARMS - 1.
ARMS = 40
AXES = {"horizontal": ((0.0, 0.0, 1.0),), "vertical": ((0.0, -1.0, 0.0),),
        "mixed": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0))}


def random_arm(seed: int) -> arm.ArmDescription:
    """2 to 6 revolute links, all horizontal-plane (vertical axes), all vertical-plane, or
    mixed axes (by seed % 3); masses 0.3 to 20 kg, lengths 0.1 to 1 m, added mass up to
    the dry mass; drag, buoyancy and friction on; lumped or strip theory (by seed % 2);
    the base 3 m down."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    kind = tuple(AXES)[seed % 3]
    links: list[arm.Link] = []
    for i in range(n):
        length, mass, radius = rng.uniform(0.1, 1.0), rng.uniform(0.3, 20.0), \
            rng.uniform(0.02, 0.08)
        axes = AXES[kind]
        axis = axes[int(rng.integers(0, len(axes)))] if i else axes[0]
        i_axial, i_cross = 0.5 * mass * radius**2, mass * (3 * radius**2 + length**2) / 12
        m_a = rng.uniform(0.0, 1.0) * mass
        links.append(arm.Link(
            name=f"l{i + 1}", length=length, radius=radius, mass=mass,
            centroid=(length / 2, 0.0, 0.0), inertia=(i_axial, i_cross, i_cross),
            origin=(links[-1].length if links else 0.0, 0.0, 0.0), axis=axis,
            added_mass=(0.0, m_a, m_a), volume=rng.uniform(0.2, 1.0) * mass / 2000.0,
            drag=rng.uniform(0.5, 30.0) * length,
            coulomb=rng.uniform(0.0, 0.1) * mass * length,
            viscous=rng.uniform(0.01, 0.2) * mass * length))
    return arm.ArmDescription(name=f"random{seed}_{kind}", links=tuple(links),
                              base=(0.0, 0.0, -3.0),
                              hydro_model="strip" if seed % 2 else "lumped")
