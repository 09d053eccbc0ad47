"""The project's executables started as processes, for the tests and the benchmarks.

``processes``: executables in process groups of their own, signalled as a terminal's
Ctrl-C does, and their CPU from /proc; ``lockstep``: one lockstep run of the process
graph as run.sh starts it, and the one-process run it must equal; ``netns``: network
namespaces for the graph as on three hosts. May import ``uw_arm_sim.model``, ``.graph``,
``.bag`` and ``.experiment``; never a node (it starts them as processes) or ``test/``.
"""
