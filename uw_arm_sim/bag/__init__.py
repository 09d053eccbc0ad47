"""Recordings: write, read, record, play and repair rosbag2 (MCAP) bags.

``bagio`` reads and writes bags without ROS; ``recorder`` and ``player`` are the nodes
behind ``uwarm record`` and ``uwarm play`` (``uwarm topics`` and ``uwarm echo`` look at
the live graph: ``uw_arm_sim.graph.introspect``). May import ``uw_arm_sim.model`` and
``uw_arm_sim.graph``; never the plant, the controller, the ocean or the experiments.
"""
