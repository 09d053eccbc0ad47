"""Experiments: scenarios, the one-process reference loops, sweeps (``sweep/``) and figures.

The only layer that puts the arm, the ocean and the controller together outside the node
graph: it may import ``uw_arm_sim.model``, ``.graph``, ``.bag``, ``uw_arm_controller``'s
law and ``uw_ocean_env``'s core, but no node.
"""
