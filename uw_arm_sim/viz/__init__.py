"""Seeing a run: its scene from the recorded arrays, an animation, live markers, Foxglove.

Above ``experiment``: it may import ``uw_arm_sim.model``, ``.graph``, ``.bag`` and
``.experiment``; ``scene`` and ``markers`` are pure numpy (no ROS), the ``node`` only
converts their markers to messages, ``live`` to Foxglove's.
"""
