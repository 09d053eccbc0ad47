"""The controller node: one command per /joint_states, from uw_arm_controller.law.

Publishes /arm/effort_commands (tau_k), /controller/estimates (the a^_k used
for tau_k) and /controller/desired_joint_states (qd_k, dqd_k), then updates
a^ by forward Euler (MODEL.md 6).

With ``arm_description`` set (a shipped arm's name or an arm file, as the plant's),
the n-link law of uw_arm_controller.nlink for that arm: its gains and trajectory are
the fields of ``nlink.NLinkControllerParams`` as parameters, its estimates the arm's
base parameters, drag and friction coefficients (named in the layout's label). The
node reads the plant's /plant/arm_description and refuses to command a plant that
runs another arm.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from uw_arm_controller import law, nlink
from uw_arm_controller.law_model import NLinkLaw, PaperLaw
from uw_arm_sim.graph import cdr, convert, params, topics
from uw_arm_sim.graph.params import (
    dataclass_names,
    declare_arm,
    declare_dataclass,
    declare_min_subscriptions,
    on_valid_change,
    refuse_undeclared,
    values_from_node,
)
from uw_arm_sim.graph.qos import graph_qos, latched_qos, peer_qos, readers_needed
from uw_arm_sim.graph.runtime import TopicErrors, run_node, wait_for_acks, when_matched
from uw_arm_sim.graph.sim_clock import StepClock
from uw_arm_sim.model import linear_params
from uw_arm_sim.model.arm import ArmDescription, model_from_description
from uw_arm_sim.model.arm_files import ARM_PARAMETER, description_from_yaml
from uw_arm_sim.model.config import RunParams
from uw_arm_sim.model.limits import check_trajectory, effort_bounds, hold_when_saturated
from uw_arm_sim.model.sea import OceanParams


class ControllerNode(Node):
    """The adaptive-robust law (or the baseline) in the loop."""

    def __init__(self, **kwargs) -> None:
        super().__init__("controller", **kwargs)
        self.step_clock = StepClock(self)  # on sim time, from the /joint_states it answers
        self.input_error = TopicErrors(self.get_logger())
        self.description = declare_arm(self, "law")
        # dt first: the n-link law's default gains are derived for the step.
        self.dt = declare_dataclass(self, RunParams, exclude=(
            "steps", "initial_q", "initial_dq"), read_only=True).dt_ns / 1e9
        self.law: PaperLaw | NLinkLaw
        if self.description is not None:
            model = model_from_description(self.description)
            structure = linear_params.structure(model)
            self.n = model.dof
            self.law = NLinkLaw(model, structure,
                                declare_nlink(self, self.description, self.dt))
            self.get_logger().info(nlink.format_gains(model, structure, self.law.params,
                                                      self.dt))
            self.estimates_label = convert.label(structure.names)
            a_hat0 = linear_params.parameters(np.zeros(self.n), model, structure, dry=True)
        else:
            self.n = 2
            self.law = PaperLaw(declare_dataclass(self, law.ControllerParams))
            self.estimates_label = convert.ESTIMATES_LABEL
            a_hat0 = np.asarray(self.law.params.a_hat0, dtype=np.float64)
        self.joint_names = self.description.joint_names if self.description is not None \
            else topics.JOINT_NAMES
        self.effort_label = convert.effort_label(self.n, self.joint_names)
        self.min_subscriptions = declare_min_subscriptions(self)
        # Gains and mode may change on the running graph, from the next step on.
        if self.description is None:
            on_valid_change(self, law.ControllerParams, dataclass_names(law.ControllerParams),
                            self.apply_params)
        else:
            desc = self.description
            on_valid_change(self, lambda values: nlink_params(values, desc),
                            dataclass_names(nlink.NLinkControllerParams), self.apply_params)
        #: why this controller does not command the plant (another arm), "" if it does
        self.mismatch = ""
        refuse_undeclared(self)  # every parameter is declared: any other one is a mistake
        #: the arm's effort limits (the plant saturates at them too), N m; None: none
        self.effort_bounds = effort_bounds(self.description) \
            if self.description is not None else None

        qos = graph_qos()
        self.pub_effort = self.create_publisher(
            Float64MultiArray, topics.relative(topics.EFFORT_COMMANDS), qos)
        self.pub_estimates = self.create_publisher(
            Float64MultiArray, topics.relative(topics.ESTIMATES), qos)
        self.pub_desired = self.create_publisher(
            JointState, topics.relative(topics.DESIRED_JOINT_STATES), qos)
        self.pack_effort = cdr.vector_packer(self.effort_label)
        self.pack_estimates = cdr.vector_packer(self.estimates_label)
        self.pack_desired = cdr.JointStatePacker(self.joint_names)
        self.joint_layout = cdr.JointStateReader(self.joint_names)
        self.create_subscription(String, topics.relative(topics.ARM_DESCRIPTION),
                                 self.on_arm_description, latched_qos())
        self.a_hat = a_hat0
        #: (dq_{k-1}, tau_{k-1}): the last step's joint speeds and applied torque
        self.previous: tuple[np.ndarray, np.ndarray] | None = None
        # /joint_states is read from the start (ros2 topic info shows the reader), and
        # answered once the answers reach the plant (and a recorder): what comes before
        # is held until then. Serialized in and out (uw_arm_sim.graph.cdr).
        #: states that came before the answers were matched; None once they are
        self.held_states: list[bytes] | None = []
        self.create_subscription(JointState, topics.relative(topics.JOINT_STATES),
                                 self.on_joint_states, peer_qos(), raw=True)
        answers = {topics.EFFORT_COMMANDS: self.pub_effort, topics.ESTIMATES: self.pub_estimates,
                   topics.DESIRED_JOINT_STATES: self.pub_desired}
        when_matched(self, {pub: readers_needed(topic, self.min_subscriptions)
                            for topic, pub in answers.items()}, self.start_answering)

    def start_answering(self) -> None:
        """The answers reach every reader they need: answer the states held meanwhile."""
        held, self.held_states = self.held_states or [], None
        for data in held:
            self.on_joint_states(data)

    def on_arm_description(self, msg: String) -> None:
        """The plant's arm: a controller for another arm must not command it."""
        try:
            plant_arm = description_from_yaml(msg.data)
        except ValueError as err:
            self.input_error(topics.ARM_DESCRIPTION, f"dropped message: {err}")
            return
        if plant_arm == self.description:
            self.mismatch = ""
            return
        mine = f"arm {self.description.name!r} ({self.description.dof} joints)" \
            if self.description is not None else f"the paper case's law (no {ARM_PARAMETER})"
        self.mismatch = (
            f"arm mismatch: the plant runs arm {plant_arm.name!r} ({plant_arm.dof} joints), "
            f"this controller {mine}: start both with the same {ARM_PARAMETER}; "
            f"no commands until then")
        self.get_logger().error(self.mismatch)

    def on_joint_states(self, data: bytes) -> None:
        if self.held_states is not None:  # not answering yet (start_answering)
            self.held_states.append(data)
            return
        if self.mismatch:
            self.input_error(topics.JOINT_STATES, f"not answered: {self.mismatch}")
            return
        try:
            stamp, q, dq = self.joint_state_of(data)
        except ValueError as err:
            self.input_error(topics.JOINT_STATES, f"dropped message: {err}")
            return
        t_ns = convert.ns_from_stamp(stamp)
        self.step_clock.set(t_ns)
        t = t_ns / 1e9
        self.a_hat = self.law.held(self.a_hat, q)
        tau, a_next = self.law.step(self.a_hat, t, q, dq, self.dt, self.previous)
        # what the joints can apply, the estimates held while a joint saturates
        tau, a_next = hold_when_saturated(tau, self.a_hat, a_next, self.effort_bounds)
        self.previous = (dq, tau)
        self.pub_effort.publish(self.pack_effort.pack(tau))  # what the plant waits for
        qd, dqd = self.law.desired(t)
        self.pub_estimates.publish(self.pack_estimates.pack(self.a_hat))
        self.pub_desired.publish(self.pack_desired.pack(stamp.sec, stamp.nanosec, qd, dqd,
                                                        _NO_EFFORT))
        self.a_hat = a_next

    def joint_state_of(self, data: bytes) -> tuple[cdr.Time, np.ndarray, np.ndarray]:
        """(stamp, q, dq) of a /joint_states message; ValueError naming what is wrong."""
        read = self.joint_layout.read(data)  # None: not laid out as the plant does
        if read is None:  # parsed and checked in full
            msg = cdr.parse_joint_state(data)
            return (msg.header.stamp, *joint_arrays(msg, self.joint_names))
        check_joint_values(*read[1:])  # names and sizes are the layout's
        return read

    @property
    def params(self) -> Any:
        """The law's parameters now (gains, mode, trajectory)."""
        return self.law.params

    def apply_params(self, params: Any) -> None:
        self.law = dataclasses.replace(self.law, params=params)
        self.get_logger().info(f"controller parameters now {params}")

    def wait_for_acks(self, timeout: float = 5.0) -> None:
        wait_for_acks((self.pub_effort, self.pub_estimates, self.pub_desired), timeout,
                      self.get_logger())


_NO_EFFORT = np.zeros(0)

#: Beyond these a joint state is absurd, not a state of this arm (rad, rad/s).
MAX_ANGLE, MAX_SPEED = 1e3, 1e3


def joint_arrays(msg: JointState | cdr.JointState, names: tuple[str, ...] = topics.JOINT_NAMES
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) in the contract's joint order; ValueError naming what is wrong."""
    n = len(names)
    if tuple(msg.name) != names:
        hint = ""
        if len(msg.name) != n and tuple(msg.name) == topics.joint_names(len(msg.name)):
            hint = (f" (the plant's arm has {len(msg.name)} joints, this controller's {n}: "
                    f"start both with the same {ARM_PARAMETER})")
        raise ValueError(f"joint names {list(msg.name)}, expected {list(names)}{hint}")
    q, dq = np.array(msg.position, dtype=np.float64), np.array(msg.velocity, dtype=np.float64)
    if q.shape != (n,) or dq.shape != (n,):
        raise ValueError(f"expected {n} positions and {n} velocities, got {q.size} and "
                         f"{dq.size}")
    check_joint_values(q, dq)
    return q, dq


def check_joint_values(q: np.ndarray, dq: np.ndarray) -> None:
    """ValueError if a position or velocity is not finite, or absurd."""
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise ValueError("non-finite position or velocity")
    if np.max(np.abs(q)) > MAX_ANGLE or np.max(np.abs(dq)) > MAX_SPEED:
        raise ValueError(f"absurd state: |q| beyond {MAX_ANGLE:g} rad or |dq| beyond "
                         f"{MAX_SPEED:g} rad/s")


def nlink_params(values: dict[str, Any], desc: ArmDescription,
                 dt: float = 0.001) -> nlink.NLinkControllerParams:
    """The n-link law's parameters from ROS parameter values.

    fluid_speed_bound <= 0 derives V_f from the arm and the default ocean
    (arm_files.speed_bound); a scenario in another sea sets it (the shipped ones do).
    Gains not among the values are derived for the step dt (nlink.default_gains).
    """
    plain = {k: list(v) if not isinstance(v, str | int | float) else v
             for k, v in values.items()}
    for name in ("K", "K_D", "amplitude", "q0"):
        if name in plain and len(plain[name]) != desc.dof:
            raise ValueError(f"{name} must have {desc.dof} entries (one per joint of arm "
                             f"{desc.name!r}), got {plain[name]}")
    params = nlink.nlink_controller(plain, desc, OceanParams(), dt)
    check_trajectory(desc, params.q0, params.amplitude, float(params.omega))
    return params


def declare_nlink(node: Node, desc: ArmDescription, dt: float) -> nlink.NLinkControllerParams:
    """Declare the fields of NLinkControllerParams (vectors of one entry per joint).

    The trajectory and mode first; then the gains, typed but without a default, so that
    those the parameters give are known: the others are derived for them, the arm, the
    trajectory and the step dt (nlink.default_gains) and set, so a scenario gets the
    same gains as the one-process reference (arm_scenario.load_arm_scenario).
    """
    n = desc.dof
    trajectory: dict[str, Any] = {"mode": "adaptive_robust", "amplitude": [0.5] * n,
                                  "omega": float(np.pi), "q0": [0.0] * n,
                                  "fluid_speed_bound": 0.0}  # 0: derived
    for name, default in trajectory.items():
        node.declare_parameter(name, default, ParameterDescriptor(
            description=f"NLinkControllerParams.{name}"))
    given: dict[str, Any] = {}
    for name in nlink.GAIN_FIELDS:
        vector = name in _VECTOR_GAINS
        declared = node.declare_parameter(
            name, Parameter.Type.DOUBLE_ARRAY if vector else Parameter.Type.DOUBLE,
            ParameterDescriptor(description=f"NLinkControllerParams.{name}"))
        if declared.type_ != Parameter.Type.NOT_SET:
            given[name] = declared.value
    derived = nlink_params({**values_from_node(node, list(trajectory)), **given}, desc, dt)
    unset = []
    for name in nlink.GAIN_FIELDS:
        if name in given:
            continue
        value: Any = getattr(derived, name)
        if name in _EMPTY_IS and not value:  # a ROS array of doubles must not be empty
            value = (_EMPTY_IS[name],) * nlink.parameter_count(desc)
        unset.append(Parameter(name, value=[float(v) for v in value]
                               if isinstance(value, tuple) else float(value)))
    for result in node.set_parameters(unset):
        if not result.successful:
            raise ValueError(f"the derived gains were refused: {result.reason}")
    return nlink_params(values_from_node(node, dataclass_names(nlink.NLinkControllerParams)), desc)


#: the gain fields that are vectors (one entry per joint, or per estimated parameter)
_VECTOR_GAINS = ("K", "K_D", "gamma_scale", "theta_min", "theta_max")
#: what () means, per parameter, for the fields that may be empty
_EMPTY_IS = {"gamma_scale": 1.0, "theta_min": -np.inf, "theta_max": np.inf}


def usage() -> str:
    """``controller --help``: what the controller is, and every parameter it declares."""
    nlink_fields = ", ".join(dataclass_names(nlink.NLinkControllerParams))
    return params.usage("controller", __doc__.split("\n\n")[0], [
        ("the controller's own parameters",
         [params.arm_declaration("law"), params.MIN_SUBSCRIPTIONS]),
        ("the run (RunParams)", params.dataclass_declarations(
            RunParams, exclude=("steps", "initial_q", "initial_dq"), read_only=True)),
        ("the paper case's law, with arm_description '' (ControllerParams; live: from the "
         "next step on)", params.dataclass_declarations(law.ControllerParams)),
    ]) + ("\nWith arm_description set, the n-link law's parameters in place of "
          f"ControllerParams': {nlink_fields} (NLinkControllerParams: one entry a joint; the "
          "gains' defaults derived for the arm and dt: nlink.default_gains).")


def main(args=None) -> int:
    return run_node("controller", ControllerNode, args, usage=usage)
