"""Recordings: write, read, record, play, repair and echo rosbag2 (MCAP) bags.

``bagio`` reads and writes bags without ROS; ``recorder`` and ``player`` are the nodes
behind ``uwarm record`` and ``uwarm play``; ``introspect`` and ``msg_text`` are
``uwarm topics`` and ``uwarm echo``. May import ``uw_arm_sim.model`` and
``uw_arm_sim.graph``; never the plant, the controller, the ocean or the experiments.
"""
