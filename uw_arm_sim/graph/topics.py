"""The topic contract of the node graph (msg_defs/CONTRACT.md), as constants.

Every node and tool takes topic names, types and QoS from here, so that the
contract is written once. The names here are the graph's at the root namespace, as bags
hold them; nodes create them relative (:func:`relative`), so ``-r __ns:=/left`` moves a
whole graph, /clock too, to /left/...; /parameter_events stays global (rcl's).
"""
from __future__ import annotations

PACKAGE = "uw_arm"

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
HYDRO_POINTS = "/plant/hydro_points"
OCEAN_CURRENT = "/ocean/current"
OCEAN_WAVE_VELOCITY = "/ocean/wave_velocity"
EFFORT_COMMANDS = "/arm/effort_commands"
ESTIMATES = "/controller/estimates"
DESIRED_JOINT_STATES = "/controller/desired_joint_states"
ACTUAL_PARAMETERS = "/plant/actual_parameters"
#: The plant's arm as YAML (uw_arm_sim.model.arm.description_to_dict), once per run, latched
#: (as /robot_description is): published only when the plant runs a described arm.
ARM_DESCRIPTION = "/plant/arm_description"
#: The plant's arm as URDF (uw_arm_sim.model.urdf.description_urdf), once per run, latched
#: as robot_state_publisher offers it: the paper case's arm too. Its joints are those of
#: /joint_states, so robot_state_publisher on it and /joint_states moves the arm in RViz.
ROBOT_DESCRIPTION = "/robot_description"

#: topic -> ROS 2 message type, in the order the plant's step produces them.
GRAPH_TOPICS: dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    HYDRO_POINTS: "std_msgs/msg/Float64MultiArray",
    ACTUAL_PARAMETERS: "std_msgs/msg/Float64MultiArray",
    OCEAN_CURRENT: "std_msgs/msg/Float64MultiArray",
    OCEAN_WAVE_VELOCITY: "std_msgs/msg/Float64MultiArray",
    EFFORT_COMMANDS: "std_msgs/msg/Float64MultiArray",
    ESTIMATES: "std_msgs/msg/Float64MultiArray",
    DESIRED_JOINT_STATES: "sensor_msgs/msg/JointState",
}

#: Topics with one message per run, not per step: transient local, depth 1 (latched).
LATCHED_TOPICS: dict[str, str] = {
    ARM_DESCRIPTION: "std_msgs/msg/String",
    ROBOT_DESCRIPTION: "std_msgs/msg/String",
}

PARAMETER_EVENTS = "/parameter_events"

#: The viz node's scene of the arm (uw_arm_sim.viz.node), a few times a second of wall time.
VIZ_MARKERS = "/viz/markers"
VIZ_TOPICS: dict[str, str] = {VIZ_MARKERS: "visualization_msgs/msg/MarkerArray"}

#: What a recording of the graph holds: the graph topics, the arm's descriptions and
#: the parameter changes made on the running graph (issued by any node, stamped in
#: sim time).
RECORDED_TOPICS: dict[str, str] = {
    **GRAPH_TOPICS,
    **LATCHED_TOPICS,
    PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent",
    **VIZ_TOPICS,
}



def relative(topic: str) -> str:
    """The name a node creates ``topic`` by: relative, resolved in the node's namespace
    (/joint_states at the root, /left/joint_states under ``-r __ns:=/left``);
    /parameter_events as rcl publishes it, global."""
    return topic if topic == PARAMETER_EVENTS else topic.lstrip("/")


def in_namespace(topic: str, namespace: str) -> str:
    """``topic`` as resolved in ``namespace`` ('/' or '' the root; '/left' or 'left')."""
    if topic == PARAMETER_EVENTS:
        return topic
    prefix = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return prefix + "/" + topic.lstrip("/")


def of_namespace(resolved: str, namespace: str) -> str:
    """The graph's name of a topic ``resolved`` in ``namespace`` (/left/joint_states in
    /left: /joint_states): the inverse of :func:`in_namespace`."""
    prefix = "/" + namespace.strip("/") if namespace.strip("/") else ""
    if prefix and resolved.startswith(prefix + "/"):
        return resolved[len(prefix):]
    return resolved


JOINT_NAMES = ("joint1", "joint2")
ESTIMATE_LABELS = ("a1", "a2", "a3", "b1", "b2")


def joint_names(n: int) -> tuple[str, ...]:
    """The joints of an n-joint arm, base first: joint1 .. jointn (the paper case's for 2)."""
    return tuple(f"joint{i + 1}" for i in range(n))

#: History depth of every per-step graph topic (reliable, volatile: uw_arm_sim.graph.qos):
#: a slow reader's margin, not a history. A reliable keep-last writer drops its oldest
#: unacknowledged sample only when this many wait, longer than a paper-case run.
QOS_DEPTH = 10000
