"""The plant node: owns simulated time and integrates the arm.

``node`` converts messages, calls ``model`` (the paper plant or a described arm), and
publishes; ``supervision`` (what to do when peers, time or the state misbehave) and
``pacing`` (real-time pacing) are pure. May import ``uw_arm_sim.model`` and
``uw_arm_sim.graph`` only.
"""
