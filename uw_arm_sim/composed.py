"""The graph in one process: ocean, plant, controller and recorder on one executor.

``ros2 run uw_arm composed --ros-args --params-file config/paper_case.yaml
-p recorder:bag_path:=bags/run`` runs what run.sh starts as four processes: the same node
classes, names, topics, parameters (``-p <node>:<name>:=<value>`` reaches one node, a
params file's sections theirs) and bag. One thread takes every callback, so no message
crosses a process or a core. A user's own node, in a process of its own, joins it as it
joins the four processes, which stay the graph's usual form.

Step 0 waits until every reader in the process has matched every writer of its topic in
the process (the recorder subscribes the plant's topics last), so the bag has the run from
step 0 whatever ``min_subscriptions`` says. The run ends when the plant's does, or on
SIGINT / SIGTERM; then the recorder drains (the other three still answering what reaches
them) and closes its bag, and the nodes leave. Exit status: the plant's (0 done, 3 peer
lost, 4 diverged), 2 for a refused parameter (named with its node, before the bag is
opened).
"""
from __future__ import annotations

import sys
from collections import Counter
from collections.abc import Iterable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from uw_arm_controller.node import ControllerNode
from uw_arm_sim.bag.recorder import Recorder
from uw_arm_sim.graph import middleware, realtime, teardown, topics
from uw_arm_sim.graph.runtime import (
    EXIT_BAD_PARAMETER,
    fast_executor,
    install_stop_handlers,
    stop_requested,
)
from uw_arm_sim.plant import node as plant_node
from uw_ocean_env.node import OceanNode

NAME = "composed"  #: its real-time options: UWARM_<OPTION>_COMPOSED (graph.realtime)


def matched_in_process(nodes: Iterable[Node]) -> bool:
    """Every publisher of a graph topic has matched every subscription to it in ``nodes``."""
    nodes = list(nodes)
    readers = Counter(s.topic_name for n in nodes for s in n.subscriptions)
    return all(p.get_subscription_count() >= readers[p.topic_name]
               for n in nodes for p in n.publishers if p.topic_name in topics.GRAPH_TOPICS)


def main(args: list[str] | None = None) -> int:
    profile = middleware.choose_profile()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_handlers()
    peers: list[Node] = []
    recorder: Recorder | None = None
    plant: plant_node.PlantNode | None = None
    status = 1  # an exception that escapes
    executor = None
    making = ""  # the node being made, to name in a refusal
    try:
        # The recorder last: a refused parameter of another node leaves any bag as it was.
        for name, make in (("ocean", OceanNode), ("controller", ControllerNode),
                           ("plant", plant_node.PlantNode)):
            making = name
            peers.append(make())
        plant = peers[-1]
        making = "recorder"
        recorder = Recorder()
        making = ""
        nodes = [*peers, recorder]
        plant.get_logger().info(f"{profile}; ocean, plant, controller and recorder in one "
                                "process")
        realtime.apply(NAME, plant.get_logger().info)
        executor = fast_executor(plant.context)
        for node in nodes:
            executor.add_node(node)
        while plant.context.ok() and not stop_requested() and not (
                recorder.plant_topics_subscribed and matched_in_process(nodes)):
            executor.spin_once(timeout_sec=0.01)
        while plant.context.ok() and not plant.done and not stop_requested():
            executor.spin_once(timeout_sec=plant.tick())
        status = plant.exit_status if plant.done else plant_node.interrupted(plant)
    except (KeyboardInterrupt, ExternalShutdownException):
        status = plant_node.interrupted(plant)
    except (ValueError, FileExistsError) as err:
        if not making:
            raise
        print(f"{NAME}: {making}: bad parameter: {err}", file=sys.stderr)
        status = EXIT_BAD_PARAMETER
    finally:
        if recorder is not None and executor is not None and recorder.context.ok():
            # Every writer is in this process and delivers as it publishes: nothing is
            # resent, so the drain need not linger while they are matched. The three
            # nodes stay in the executor: it may hold callbacks of theirs still to run.
            recorder.drain_linger_s = recorder.drain_quiet_s
            recorder.drain_and_close(executor)
        for node in peers:
            node.wait_for_acks()  # type: ignore[attr-defined]
        if recorder is not None:
            recorder.close()
        teardown.exit_after(teardown.TEARDOWN_S, status)
        if executor is not None:
            executor.shutdown()
        for node in [*peers, *([recorder] if recorder is not None else [])]:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
