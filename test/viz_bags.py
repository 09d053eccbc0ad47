"""Bags of short closed-loop runs made in this process (the one-process references and
the project's bag writer), holding what the plant, ocean and controller publish and the
ocean's and the controller's parameters on /parameter_events, for the tests of the views
(no node started)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from uw_arm_controller.nlink import NLinkControllerParams
from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment import arm_loop, closed_loop
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.experiment.scenario import load_scenario, scenario_path
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.model import urdf
from uw_arm_sim.model.arm_files import description_yaml
from uw_arm_sim.model.sea import OceanParams

T = bagio.TYPESTORE.types
PARAMETER_EVENTS = "/parameter_events"


def _value(v: object) -> object:
    kw = dict(type=0, bool_value=False, integer_value=0, double_value=0.0, string_value="",
              byte_array_value=np.zeros(0, np.uint8), bool_array_value=np.zeros(0, bool),
              integer_array_value=np.zeros(0, np.int64),
              double_array_value=np.zeros(0, np.float64), string_array_value=[])
    if isinstance(v, str):
        kw.update(type=4, string_value=v)
    elif isinstance(v, int):
        kw.update(type=2, integer_value=v)
    elif isinstance(v, float):
        kw.update(type=3, double_value=v)
    else:
        kw.update(type=8, double_array_value=np.asarray(v, dtype=np.float64))
    return T["rcl_interfaces/msg/ParameterValue"](**kw)


def parameter_event(node: str, params: object) -> object:
    """The declarations of node ``node``'s parameters, the fields of the dataclass
    ``params``, as rclpy publishes them on /parameter_events."""
    params = [T["rcl_interfaces/msg/Parameter"](name=f.name, value=_value(
        tuple(float(x) for x in getattr(params, f.name))
        if isinstance(getattr(params, f.name), tuple) else getattr(params, f.name)))
        for f in dataclasses.fields(params)]
    return T["rcl_interfaces/msg/ParameterEvent"](
        stamp=convert.stamp_from_ns(0, T["builtin_interfaces/msg/Time"]), node=f"/{node}",
        new_parameters=params, changed_parameters=[], deleted_parameters=[])


def scenario_controller(scenario: str) -> NLinkControllerParams | None:
    """The n-link controller's parameters of an arm scenario (None for the paper case)."""
    path = scenario_path(scenario)
    try:
        load_scenario(path)
    except ValueError:
        return load_arm_scenario(path).controller
    return None


def simulate(scenario: str, steps: int) -> tuple[dict[str, np.ndarray], dict[str, str],
                                                 tuple[str, ...], OceanParams, int]:
    """(run, latched texts, joint names, ocean, dt_ns) of ``steps`` steps of a scenario."""
    path = scenario_path(scenario)
    try:
        sc = load_scenario(path)
    except ValueError:
        asc = load_arm_scenario(path)
        asc = dataclasses.replace(asc, run=dataclasses.replace(asc.run, steps=steps))
        desc = asc.description
        latched = {topics.ARM_DESCRIPTION: description_yaml(desc),
                   topics.ROBOT_DESCRIPTION: urdf.robot_description(desc)}
        return arm_loop.simulate(asc), latched, desc.joint_names, asc.ocean, asc.run.dt_ns
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps))
    latched = {topics.ROBOT_DESCRIPTION:
               urdf.description_urdf(urdf.paper_description_of(sc.arm))}
    return closed_loop.simulate(sc), latched, topics.JOINT_NAMES, sc.ocean, sc.run.dt_ns


def write_run_bag(path: Path, scenario: str, steps: int) -> dict[str, np.ndarray]:
    """Write the bag of ``steps`` steps of ``scenario``; return the run's arrays."""
    run, latched, names, ocean, dt_ns = simulate(scenario, steps)
    f64 = T["std_msgs/msg/Float64MultiArray"]
    with bagio.BagWriter(path) as bag:
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.DESIRED_JOINT_STATES,
                      topics.HYDRO_POINTS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY):
            bag.add_topic(topic, topics.GRAPH_TOPICS[topic])
        for topic in latched:
            bag.add_topic(topic, topics.LATCHED_TOPICS[topic], bagio.offered_qos(topic))
        bag.add_topic(PARAMETER_EVENTS, topics.RECORDED_TOPICS[PARAMETER_EVENTS])
        for topic, text in latched.items():
            bag.write_message(topic, 0, T["std_msgs/msg/String"](data=text))
        bag.write_message(PARAMETER_EVENTS, 0, parameter_event("ocean", ocean))
        controller = scenario_controller(scenario)
        if controller is not None:
            bag.write_message(PARAMETER_EVENTS, 0, parameter_event("controller", controller))
        for k in range(len(run["t"])):
            ns = k * dt_ns
            stamp = convert.stamp_from_ns(ns, T["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            for topic, q, dq in ((topics.JOINT_STATES, run["q"][k], run["dq"][k]),
                                 (topics.DESIRED_JOINT_STATES, run["qd"][k], run["dqd"][k])):
                header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
                bag.write_message(topic, ns, T["sensor_msgs/msg/JointState"](
                    header=header, name=list(names), position=np.asarray(q, np.float64),
                    velocity=np.asarray(dq, np.float64), effort=np.zeros(len(names))))
            for topic, key in ((topics.HYDRO_POINTS, "points"),
                               (topics.OCEAN_CURRENT, "current"),
                               (topics.OCEAN_WAVE_VELOCITY, "wave")):
                bag.write_message(topic, ns, convert.multiarray_from_points(run[key][k], f64))
    return run


def pinocchio_configuration(model: Any, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration of joint angles q: (cos, sin) for a continuous joint."""
    config: list[float] = []
    for j in range(1, model.njoints):
        config += [np.cos(q[j - 1]), np.sin(q[j - 1])] if model.joints[j].nq == 2 \
            else [q[j - 1]]
    return np.array(config)


def pinocchio_points(urdf_text: str, q: np.ndarray) -> np.ndarray:
    """The joints' world positions and the arm's tip, (n + 1, 3), m, by Pinocchio on the
    URDF the plant publishes (its tip frame ``tip``, or ``uw_arm_tip`` added to an arm's
    own URDF)."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pinocchio_configuration(model, q))
    tip = urdf.TIP_LINK if model.existFrame(urdf.TIP_LINK) else urdf.ADDED_TIP
    joints = [data.oMi[j].translation for j in range(1, model.njoints)]
    return np.array([*joints, data.oMf[model.getFrameId(tip)].translation])
