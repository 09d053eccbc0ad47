"""The topic contract in code (msg_defs/CONTRACT.md): what every node shares.

Topic names and layouts (``topics``), QoS (``qos``), message <-> array conversion
(``convert``), ROS parameters from the core's dataclasses (``params``), and the node
runtime: signals, spinning, the one ``main`` every node runs through (``runtime``), and
the nodes' sim time from their steps' stamps (``sim_clock``).
May import rclpy, ROS messages and ``uw_arm_sim.model``; never a node, the controller,
the ocean, the bag tools or the experiments.
"""
