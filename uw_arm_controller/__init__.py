"""The adaptive and robust controller: the law (pure) and its node.

``law`` is the paper case's law, ``nlink`` the law for any described arm, ``law_model``
the one call the node makes for either; ``node`` converts, calls, publishes. May import
``uw_arm_sim.model`` and ``uw_arm_sim.graph`` only (not the plant, the ocean, the bag
tools or the experiments).
"""
