"""The topic contract in code (msg_defs/CONTRACT.md): what every node shares.

Topic names and layouts (``topics``), QoS (written once, ROS-free, in ``qos_policy``;
rclpy profiles in ``qos``), message <-> array conversion and the one message-type lookup
(``convert``), ROS parameters from the core's dataclasses (``params``), and the node
runtime: signals, spinning, the one ``main`` every node runs through (``runtime``), and
the nodes' sim time from their steps' stamps (``sim_clock``); the one progress line
(``progress``); the live graph seen from outside, ``uwarm topics`` and ``uwarm echo``
(``introspect``, and ``msg_text``: a message as echo prints it).
May import rclpy, ROS messages and ``uw_arm_sim.model``; never a node, the controller,
the ocean, the bag tools or the experiments.
"""
