"""The undersea arm's simulation, and what every node and tool of the project shares.

Layers, each a subpackage; an import may only point down this list (test/test_layers.py):

- ``cli``: the ``uwarm`` command line; ``composed``: the four nodes in one process
  (``ros2 run uw_arm composed``); may import anything.
- ``viz``: what a view of a run draws (pure), the animation, the viz node, the Foxglove
  bridge; the model, the graph, the bag tools and the experiments.
- ``harness``: the executables started as processes, for the tests and the benchmarks;
  the model, the graph, the bag tools and the experiments, never a node (it starts them).
- ``experiment``: scenarios, the one-process reference loops, sweeps, figures; may import
  the model, the graph, the bag tools, the controller's law and the ocean's core.
- ``plant``: the plant node and what it steps; the model and the graph.
- ``bag``: record, play, read, repair; the model and the graph.
- ``graph``: the topic contract in code (names, QoS, conversions, parameters, the node
  runtime), and the live graph seen from outside (topics, echo); the model only.
- ``model``: the arm and the sea as math, pure numpy; nothing of the project outside it.

``uw_arm_controller`` and ``uw_ocean_env`` stand beside ``plant``: they import the model
and the graph only, never each other or the plant.
"""
