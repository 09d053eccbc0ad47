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
them) and closes its bag, and the nodes leave.

``--without controller`` (or ocean, recorder; before ``--ros-args``) leaves a node out, for
one of the user's own in another process: the plant waits for it as for any peer, and the
recorder's drain lingers again for its writers (they may resend).

Exit status: the plant's (0 done, 3 peer lost, 4 diverged), 2 for a refused parameter
(named with its node, before the bag is opened) or argument.
"""
from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Iterable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from uw_arm_controller.node import ControllerNode
from uw_arm_controller.node import usage as controller_usage
from uw_arm_sim.bag.recorder import Recorder
from uw_arm_sim.bag.recorder import usage as recorder_usage
from uw_arm_sim.graph import middleware, realtime, teardown, topics
from uw_arm_sim.graph.params import refusal
from uw_arm_sim.graph.runtime import (
    EXIT_BAD_PARAMETER,
    fast_executor,
    install_stop_handlers,
    stop_requested,
)
from uw_arm_sim.graph.runtime import init as runtime_init  # rclpy.init, or a refusal
from uw_arm_sim.plant import node as plant_node
from uw_ocean_env.node import OceanNode
from uw_ocean_env.node import usage as ocean_usage

NAME = "composed"  #: its real-time options: UWARM_<OPTION>_COMPOSED (graph.realtime)
PEERS = {"ocean": OceanNode, "controller": ControllerNode}  #: the nodes --without may leave out
#: each node's --help
USAGES = {"ocean": ocean_usage, "controller": controller_usage, "plant": plant_node.usage,
          "recorder": recorder_usage}


def parse_args(argv: list[str]) -> argparse.Namespace:
    """composed's own arguments (those before ``--ros-args``); exits 2 on a bad one."""
    parser = argparse.ArgumentParser(
        prog=NAME, description="ocean, plant, controller and recorder in one process; "
        "ROS arguments follow --ros-args (parameters as -p <node>:<name>:=<value>, "
        "-r __ns:=/NAME puts all four under /NAME)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit status: the plant's (0 done, 3 peer lost, 4 diverged), 2 a refused "
        "parameter or argument\n\nthe nodes' parameters, as each one's --help gives them:\n\n"
        + "\n\n".join(f"--- {name} ---\n{usage()}" for name, usage in USAGES.items()))
    parser.add_argument("--without", nargs="+", default=[], metavar="NODE",
                        choices=[*PEERS, "recorder"],
                        help="leave these out, for a node of your own in another process "
                        f"(of: {', '.join([*PEERS, 'recorder'])})")
    try:
        own = remove_ros_args(argv)[1:]
    except RuntimeError as err:  # rclpy's RCLInvalidROSArgsError: rcl could not parse them
        parser.exit(2, f"{NAME}: bad ROS arguments: {str(err).split(', at ')[0]}\n")
    return parser.parse_args(own)


def matched_in_process(nodes: Iterable[Node]) -> bool:
    """Every publisher of a graph topic has matched every subscription to it in ``nodes``."""
    nodes = list(nodes)
    readers = Counter(s.topic_name for n in nodes for s in n.subscriptions)
    return all(p.get_subscription_count() >= readers[p.topic_name]
               for n in nodes for p in n.publishers
               if topics.of_namespace(p.topic_name, n.get_namespace()) in topics.GRAPH_TOPICS)


def main(args: list[str] | None = None) -> int:
    without = set(parse_args(sys.argv if args is None else args).without)
    profile = middleware.choose_profile()
    if not runtime_init(NAME, args):
        return EXIT_BAD_PARAMETER
    install_stop_handlers()
    nodes: list[Node] = []  # as they are made; the recorder last
    recorder: Recorder | None = None
    plant: plant_node.PlantNode | None = None
    status = 1  # an exception that escapes
    executor = None
    making = ""  # the node being made, to name in a refusal
    try:
        # The recorder last: a refused parameter of another node leaves any bag as it was.
        for name, make in [*((n, m) for n, m in PEERS.items() if n not in without),
                           ("plant", plant_node.PlantNode)]:
            making = name
            nodes.append(make())
        plant = nodes[-1]
        if "recorder" not in without:
            making = "recorder"
            recorder = Recorder()
            nodes.append(recorder)
        making = ""
        plant.get_logger().info(f"{profile}; {', '.join(n.get_name() for n in nodes)} in one "
                                "process" + (f", without {', '.join(sorted(without))}"
                                             if without else ""))
        realtime.apply(NAME, plant.get_logger().info)
        executor = fast_executor(plant.context)
        for node in nodes:
            executor.add_node(node)
        while plant.context.ok() and not stop_requested() and not (
                (recorder is None or recorder.plant_topics_subscribed)
                and matched_in_process(nodes)):
            executor.spin_once(timeout_sec=0.01)
        plant_node.run_steps(plant, executor)
        status = plant.exit_status if plant.done else plant_node.interrupted(plant)
    except (KeyboardInterrupt, ExternalShutdownException):
        status = plant_node.interrupted(plant)
    except (ValueError, FileExistsError, ParameterException) as err:
        if not making:
            raise
        text = refusal(err) if isinstance(err, ParameterException) else err
        print(f"{NAME}: {making}: bad parameter: {text}", file=sys.stderr)
        status = EXIT_BAD_PARAMETER
    finally:
        if recorder is not None:
            if executor is not None and recorder.context.ok():
                if not without:
                    # Every writer is in this process and delivers as it publishes: nothing
                    # is resent, so the drain need not linger while they are matched.
                    recorder.drain_linger_s = recorder.drain_quiet_s
                # The other nodes stay in the executor: it may hold callbacks of theirs.
                recorder.drain(executor)
            recorder.close()
        for node in nodes:
            if node is not recorder:
                node.wait_for_acks()  # type: ignore[attr-defined]
        teardown.exit_after(teardown.TEARDOWN_S, status)
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
