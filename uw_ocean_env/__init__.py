"""The ocean: waves and currents in time (``ocean``, pure numpy) and the node that
publishes them at the arm's hydro points (``node``).

The sea's parameters and bounds live in ``uw_arm_sim.model.sea`` (the controller needs
them too); ``ocean`` re-exports them. May import ``uw_arm_sim.model`` and
``uw_arm_sim.graph`` only.
"""
