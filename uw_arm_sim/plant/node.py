"""The plant node: owns simulated time and integrates the arm (uw_arm_sim.plant.model).

With ``arm_description`` empty (the default) it is the paper case's plant
(uw_arm_sim.model.paper_arm, its constants as parameters); with a shipped arm's name
(config/arms/<name>.yaml) or a path to an arm file, that arm (uw_arm_sim.model.dynamics:
n joints named as the arm names them, joint1..jointn by default, one hydro point per
link, or strip_points per link), whose
description it publishes once on /plant/arm_description. Either arm it publishes once
as URDF on /robot_description (uw_arm_sim.model.urdf), latched as robot_state_publisher
offers it.

Per step k it publishes /clock, /joint_states, /plant/hydro_points and
/plant/actual_parameters. In ``lockstep`` timing it then waits for
/arm/effort_commands and both ocean topics of step k before it steps; in
``realtime`` timing, once step 0 is answered, it steps on a wall-clock schedule,
holding the last command as ros2_control does (an overrun skips the slots missed) while
it answered a state at most ``max_command_age`` steps before (it reads the stamps of
/controller/desired_joint_states for that, uw_arm_sim.plant.staleness). A peer that
stops answering, a stale command, and a diverging state each end in the configured safe
action (msg_defs/CONTRACT.md).
"""
from __future__ import annotations

import time
from collections import deque

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import Executor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from uw_arm_sim.graph import cdr, convert, params, topics
from uw_arm_sim.graph.params import (
    Declared,
    dataclass_declarations,
    dataclass_from_node,
    dataclass_names,
    declare_arm,
    declare_dataclass,
    refuse_undeclared,
)
from uw_arm_sim.graph.progress import Progress
from uw_arm_sim.graph.qos import graph_qos, latched_qos, matched
from uw_arm_sim.graph.runtime import (
    EXIT_BAD_PARAMETER,  # noqa: F401 (one of the plant's exit statuses)
    WAIT_LOG_PERIOD_S,
    TopicErrors,
    fast_executor,
    run_node,
    stop_requested,
    wait_for_acks,
)
from uw_arm_sim.graph.sim_clock import StepClock
from uw_arm_sim.model import paper_arm
from uw_arm_sim.model.arm_files import description_yaml
from uw_arm_sim.model.config import RunParams
from uw_arm_sim.model.describe import arm_table
from uw_arm_sim.model.limits import VelocityWatch
from uw_arm_sim.plant.model import DescribedPlant, PaperPlant
from uw_arm_sim.plant.pacing import Pacer
from uw_arm_sim.plant.staleness import AgeCounts, Answers
from uw_arm_sim.plant.supervision import SupervisionParams, answer_timeout, safe_torque

INPUTS = (topics.EFFORT_COMMANDS, topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY)
#: input -> the plant's topics its publisher answers (the lockstep order of CONTRACT.md)
ANSWERS = {topics.EFFORT_COMMANDS: (topics.JOINT_STATES,),
           topics.OCEAN_CURRENT: (topics.CLOCK, topics.HYDRO_POINTS),
           topics.OCEAN_WAVE_VELOCITY: (topics.CLOCK, topics.HYDRO_POINTS)}

#: Answers a lost controller must give before lockstep resumes, and steps under the
#: safe action after that while answers still in flight drain.
RESUME_SETTLE_STEPS = 10

#: The plant's parameters beside its dataclasses' (declared in PlantNode.__init__).
OWN: dict[str, Declared] = {d[0]: d for d in (
    ("joint_stops", False, ParameterDescriptor(
        description="true: the joints' position limits stop them (the arm file's "
        "joint_stops too); a bool (read-only: set at start)", read_only=True)),
    ("min_subscriptions", 1, ParameterDescriptor(
        description="readers each of /joint_states and /plant/hydro_points must have before "
        "step 0 (one fewer on /clock and /plant/actual_parameters): 1 the peers alone, 2 "
        "with a recorder; a count (read-only: set at start)", read_only=True,
        integer_range=[IntegerRange(from_value=0, to_value=100, step=1)])),
    ("ack_timeout", 5.0, ParameterDescriptor(
        description="wall time to wait at the end until every reader has the last "
        "messages, s (live)",
        floating_point_range=[FloatingPointRange(from_value=0.0, to_value=600.0)])),
    ("input_mode", "answer", ParameterDescriptor(
        description="'answer' (the peers answer each step) or 'queue' (re-simulation from "
        "a recording: the k-th message of each input is step k's) (read-only: set at "
        "start)", read_only=True)),
)}

#: Exit statuses of main().
EXIT_DONE, EXIT_ERROR, EXIT_PEER_LOST, EXIT_DIVERGED = 0, 1, 3, 4  # 2: EXIT_BAD_PARAMETER


class PlantNode(Node):
    """The undersea arm (MODEL.md 4), stepped once per lockstep round or per wall tick."""

    def __init__(self, **kwargs) -> None:
        super().__init__("plant", **kwargs)
        self.step_clock = StepClock(self)  # on sim time, the node is at the step it published
        self.input_error = TopicErrors(self.get_logger())
        desc = declare_arm(self, "plant")
        stops = self.declare_parameter(*OWN["joint_stops"]).value
        if stops and (desc is None or all(link.position_limits is None for link in desc.links)):
            arm = "the paper case's arm" if desc is None else f"arm {desc.name!r}"
            raise ValueError(f"joint_stops: {arm} has no joint with position limits to stop at")
        self.model = DescribedPlant(desc, joint_stops=stops) if desc is not None else \
            PaperPlant(declare_dataclass(self, paper_arm.ArmParams, read_only=True))
        #: the joints' speeds against their velocity limits, reported at the end
        self.velocity_watch = VelocityWatch.of(desc) if desc is not None else None
        if desc is not None:  # what the arm is as run: each value, and where it came from
            self.get_logger().info("the arm as the plant runs it:\n" + arm_table(
                self.get_parameter("arm_description").value, joint_stops=stops))
        self.n = n = self.model.dof
        # The arm, the run and its supervision are fixed at start (read-only).
        self.run = declare_run(self, n)
        self.sup = declare_dataclass(self, SupervisionParams, read_only=True)
        #: s of wall time a step takes when paced (real time, or under the safe action)
        self.period = self.run.dt / self.sup.real_time_factor
        # Readers each of /joint_states and /plant/hydro_points must have before
        # step 0: 1 for the peers alone, 2 with a recorder.
        self.min_subscriptions = self.declare_parameter(*OWN["min_subscriptions"]).value
        # Live: the wait for acknowledgements at the end takes the value set last.
        self.ack_timeout = self.declare_parameter(*OWN["ack_timeout"]).value
        self.add_post_set_parameters_callback(self.on_parameters_set)
        # "answer": peers answer the step just published (a second message for a step
        # is refused). "queue": re-simulation from a recording: the k-th message of
        # each input topic is step k's, whenever it comes, before step 0 too.
        self.input_mode = self.declare_parameter(*OWN["input_mode"]).value
        if self.input_mode not in ("answer", "queue"):
            raise ValueError(f"input_mode must be 'answer' or 'queue', got {self.input_mode!r}")
        refuse_undeclared(self)  # every parameter is declared: any other one is a mistake

        qos = graph_qos()
        self.pub_clock = self.create_publisher(Clock, topics.relative(topics.CLOCK), qos)
        self.pub_joints = self.create_publisher(
            JointState, topics.relative(topics.JOINT_STATES), qos)
        self.pub_points = self.create_publisher(
            Float64MultiArray, topics.relative(topics.HYDRO_POINTS), qos)
        self.pub_actual = self.create_publisher(
            Float64MultiArray, topics.relative(topics.ACTUAL_PARAMETERS), qos)
        # Offered in the paper case too (with no message), so that the controller's
        # reader of it is no "subscriber without publisher" (ros2 doctor).
        self.pub_description = self.create_publisher(
            String, topics.relative(topics.ARM_DESCRIPTION), latched_qos())
        if self.model.description is not None:  # latched: once, for any reader, any time
            self.pub_description.publish(String(data=description_yaml(self.model.description)))
        # The arm as ROS describes arms, as robot_state_publisher offers it (latched).
        self.pub_robot_description = self.create_publisher(
            String, topics.relative(topics.ROBOT_DESCRIPTION), latched_qos())
        self.pub_robot_description.publish(String(data=self.model.urdf()))
        # Step 0 waits until each publisher has matched these readers and every one of its
        # topic discovered (qos.matched): the topics are volatile. /clock's readers (the
        # ocean, a recorder) are discovered with their node's /plant/hydro_points reader.
        m = self.min_subscriptions
        self.readers_needed = {self.pub_joints: m, self.pub_points: m,
                               self.pub_clock: m - 1, self.pub_actual: m - 1}
        self.joint_names = list(self.model.joint_names)
        self.effort_label = convert.effort_label(n, self.model.joint_names)
        self.actual_label = convert.label(self.model.labels)
        # Serialized in and out (uw_arm_sim.graph.cdr): no message objects on the hot path.
        self.subs = {
            topic: self.create_subscription(
                Float64MultiArray, topics.relative(topic),
                lambda data, topic=topic: self.on_input(topic, data),
                qos, raw=True)
            for topic in INPUTS
        }
        #: real time: the states the commands answered, from the desired states' stamps
        self.sub_desired = self.create_subscription(
            JointState, topics.relative(topics.DESIRED_JOINT_STATES), self.on_desired, qos,
            raw=True) if self.realtime_answers() else None
        self.pack_joints = cdr.JointStatePacker(self.joint_names)
        self.pack_actual = cdr.vector_packer(self.actual_label)

        self.k = 0
        self.x = np.concatenate((self.run.initial_q, self.run.initial_dq)).astype(np.float64)
        if self.x.shape != (2 * n,):
            raise ValueError(f"initial_q and initial_dq must have {n} entries each (one per "
                             f"joint), got {list(self.run.initial_q)} and "
                             f"{list(self.run.initial_dq)}")
        self.effort = np.zeros(n)
        self.points = self.model.hydro_points(self.x[:n])
        # The arm fixes its count of hydro points: one layout for what the plant sends on
        # /plant/hydro_points and for the ocean's answers at those points.
        self.pack_points = cdr.points_packer(len(self.points))
        # How the peers lay out the inputs (cdr.MultiArrayReader: read without parsing).
        self.effort_layout = cdr.MultiArrayReader(cdr.vector_packer(self.effort_label), n)
        self.points_layout = cdr.MultiArrayReader(self.pack_points, self.points.size)
        self.inputs: dict[str, np.ndarray] = {}
        self.queued: dict[str, deque[np.ndarray]] = {t: deque() for t in INPUTS}
        self.ocean_answers = {topics.OCEAN_CURRENT: 0, topics.OCEAN_WAVE_VELOCITY: 0}
        self.lockstep_from: int | None = None  # the step a returned controller answers first
        self.held = {topics.EFFORT_COMMANDS: np.zeros(n),
                     topics.OCEAN_CURRENT: np.zeros(self.points.shape),
                     topics.OCEAN_WAVE_VELOCITY: np.zeros(self.points.shape)}
        self.answers = Answers()  # real time: the newest command and the state it answered
        #: None until the first command: whether the controller stamps its answers
        self.stamped: bool | None = None
        self.ages = AgeCounts(self.sup.max_command_age)
        self.started = False
        self.waiting_since = 0.0  # monotonic s, when step k was published
        #: the inputs missing when a peer was lost (empty: none lost)
        self.lost: set[str] = set()
        self.safe_until_k = 0
        self.resumable = False
        self.commands_since_loss = 0
        self.pacer: Pacer | None = None
        self.done = False
        self.exit_status = EXIT_DONE
        self.progress = Progress(self.run.steps, self.get_logger().name, unit="steps",
                                 period=None, redraw=0.25, sim_dt=self.run.dt_ns / 1e9,
                                 started=False)  # on a terminal only, from the first step

    def on_parameters_set(self, params: list) -> None:
        """The live parameters (the others are read-only), validated by their ranges."""
        for p in params:
            if p.name == "ack_timeout":
                self.ack_timeout = p.value

    # -- the schedule: main() calls tick() between callbacks -----------------------------

    def tick(self) -> float:
        """Advance what is due now; how long main() may wait for callbacks, s."""
        if not self.started:
            self.try_start()
            log_what_step_0_waits_for(self)
            return 0.01
        now = time.monotonic()
        if self.pacer is not None:  # real time, or a lockstep run under its safe action
            if now >= self.pacer.deadline(self.k + 1):
                missed = self.pacer.missed
                late = self.pacer.record(self.k + 1, now)
                if self.pacer.missed > missed:
                    self.log_overrun(late, self.pacer.missed - missed)
                self.step_paced()
            return 0.0 if self.pacer is None else max(0.0, self.pacer.deadline(self.k + 1) - now)
        if now - self.waiting_since > answer_timeout(self.k, self.sup):
            self.on_peer_timeout()
        return 0.05

    def log_overrun(self, late: float, missed: int) -> None:
        """Say (once a second at most) that step k + 1 began late and slots were skipped."""
        self.get_logger().warning(
            f"overrun: step {self.k + 1} began {late * 1e3:.1f} ms late; {missed} missed "
            f"slots skipped, not caught up ({self.pacer.missed} so far)",
            throttle_duration_sec=1.0)

    def try_start(self) -> None:
        """Publish step 0 once the peers (and a recorder, if asked for) have matched."""
        if not all(matched(self, pub, n) for pub, n in self.readers_needed.items()):
            return
        if self.input_mode == "answer" and self.answerers_not_listening():
            return
        if min(s.get_publisher_count() for s in self.subs.values()) < 1:
            return
        desired = self.sub_desired
        if desired is not None and desired.get_publisher_count() < self.count_publishers(
                desired.topic_name):  # its stamps from the first answer on
            return
        self.started = True
        desc = self.model.description
        arm = f"arm {desc.name!r} ({self.n} joints, {self.points.shape[0]} hydro points)" \
            if desc is not None else "the paper case's arm"
        self.get_logger().info(
            f"peers matched; running {self.run.steps} steps of {self.run.dt} s "
            f"({self.sup.timing}) of {arm}")
        self.publish_step()
        self.step_queued()

    def answerers_not_listening(self) -> list[str]:
        """Each node that publishes an input but does not read yet what it answers, as
        ``<node> reads no <topic>``: the topics are volatile, so a peer that has not
        matched step 0 would never answer it. Empty: every answering node listens."""
        def nodes(infos: list) -> set[str]:
            return {"/".join((i.node_namespace.rstrip("/"), i.node_name)) for i in infos}

        ns = self.get_namespace()
        missing = []
        for topic, answered in ANSWERS.items():
            writers = nodes(self.get_publishers_info_by_topic(self.subs[topic].topic_name))
            for read in answered:
                resolved = topics.in_namespace(read, ns)
                missing += [f"{writer} reads no {resolved}" for writer in sorted(
                    writers - nodes(self.get_subscriptions_info_by_topic(resolved)))]
        return list(dict.fromkeys(missing))

    # -- inputs -------------------------------------------------------------------------

    def on_input(self, topic: str, data: bytes) -> None:
        if self.done:  # the run is over; an answer to its last state changes nothing
            return
        try:
            value = self.checked_input(topic, data)
        except ValueError as err:
            self.input_error(topic, f"dropped message: {err}")
            return
        if self.input_mode == "queue":
            self.queued[topic].append(value)
            self.step_queued()
            return
        if not self.started:
            self.input_error(topic, "dropped a message that came before step 0")
            return
        step = None  # the controller answers the step it was last sent
        if topic in self.ocean_answers:  # the ocean answers every step, in order
            step = self.ocean_answers[topic]
            self.ocean_answers[topic] += 1
        if self.pacer is not None or self.lost:
            self.held[topic] = value
            if topic == topics.EFFORT_COMMANDS:
                self.commands_since_loss += 1
                self.take_command(value)
            return
        if step is not None and step != self.k:
            if step > self.k:  # the ocean cannot answer a step not yet published
                self.input_error(topic, f"dropped an answer for step {step} at step {self.k}")
            return  # an answer to a step taken under the safe action
        if topic in self.inputs:
            self.input_error(topic, f"dropped a second message for step {self.k}")
            return
        self.inputs[topic] = value
        if len(self.inputs) == len(INPUTS):
            self.step_lockstep()

    def realtime_answers(self) -> bool:
        """Real-time timing with peers that answer (not a re-simulation's queue)."""
        return self.sup.timing == "realtime" and self.input_mode == "answer"

    def take_command(self, tau: np.ndarray) -> None:
        """A real-time command: paired with its desired state's stamp, or (a controller
        that sends none, decided at its first command) taken as answering state k."""
        if self.stamped is None:
            self.stamped = self.sub_desired is not None and \
                self.sub_desired.get_publisher_count() > 0
        self.answers.command(tau)
        if not self.stamped:
            self.answers.state_answered(self.k)

    def on_desired(self, data: bytes) -> None:
        """The stamp of a desired state: the state the command sent with it answered."""
        if self.done or not self.started or self.stamped is False:
            return
        try:
            j, rest = divmod(cdr.stamp_ns(data), self.run.dt_ns)
            if rest or not 0 <= j <= self.k:
                raise ValueError(f"stamp of no published state (step {j}, {rest} ns after)")
        except ValueError as err:
            self.input_error(topics.DESIRED_JOINT_STATES, f"dropped message: {err}")
            return
        self.answers.state_answered(j)

    def checked_input(self, topic: str, data: bytes) -> np.ndarray:
        """The input as an array; ValueError naming what is wrong with it."""
        # The peers' layout is read at once; None: other bytes, parsed and checked in full.
        if topic == topics.EFFORT_COMMANDS:
            limit, what = self.sup.max_torque, "torque"
            value = self.effort_layout.data(data)
            if value is None:
                value = convert.vector_from_multiarray(
                    cdr.parse_multiarray(data), expected_len=self.n, label=self.effort_label)
        else:
            limit, what = self.sup.max_fluid_speed, "fluid speed"
            value = self.points_layout.data(data)
            if value is not None:
                value = value.reshape(self.points.shape)
            else:
                value = convert.points_from_multiarray(cdr.parse_multiarray(data))
                if value.shape != self.points.shape:
                    raise ValueError(f"expected {self.points.shape[0]} points, "
                                     f"got {value.shape[0]}")
        if not np.all(np.isfinite(value)):
            raise ValueError("non-finite values")
        if np.max(np.abs(value), initial=0.0) > limit:
            raise ValueError(f"{what} {np.max(np.abs(value)):.3g} beyond the limit {limit:g}")
        return value

    # -- stepping -----------------------------------------------------------------------

    def step_queued(self) -> None:
        """Re-simulation: take every step whose inputs have all come."""
        while self.started and not self.done and all(self.queued.values()):
            self.inputs = {t: q.popleft() for t, q in self.queued.items()}
            self.step_lockstep()

    def step_lockstep(self) -> None:
        tau = self.inputs[topics.EFFORT_COMMANDS]
        u_fluid = self.inputs[topics.OCEAN_CURRENT] + self.inputs[topics.OCEAN_WAVE_VELOCITY]
        self.held.update(self.inputs)
        self.inputs.clear()
        if self.realtime_answers():  # step 0: its command starts the pairing
            self.take_command(tau)
        self.integrate(tau, u_fluid)
        if self.realtime_answers() and not self.done:
            # The wall-clock schedule starts once step 0 is answered (a peer's start-up
            # is no part of it): step k, just published, is on time, k + 1 due a period on.
            self.pacer = Pacer(self.period, time.monotonic() - self.k * self.period)

    def step_paced(self) -> None:
        """A wall-clock step: the last command (or the safe action), the last fluid."""
        if self.lost and self.lockstep_from is None and self.peers_back():
            # Answers still in flight from before are let through for a few steps.
            self.lockstep_from = self.k + RESUME_SETTLE_STEPS
        if self.k >= self.run.steps:  # the slot after the last step: no step, none counted
            self.finish(EXIT_DONE, f"finished at step {self.k}")
            return
        u_fluid = self.held[topics.OCEAN_CURRENT] + self.held[topics.OCEAN_WAVE_VELOCITY]
        # Aged in steps from the state the command answered, not by the wall clock: after
        # a stall of the plant itself, the last command still answers the last state.
        newest = self.answers.newest
        if not self.lost and self.ages.record(self.k, newest) and newest is not None:
            tau = newest[0]
        else:
            tau = safe_torque(self.x[self.n:], self.sup)
        self.integrate(tau, u_fluid)
        if self.lockstep_from is not None and self.k >= self.lockstep_from and not self.done:
            self.get_logger().info(f"peers back: lockstep again from step {self.k}")
            self.lost, self.pacer, self.lockstep_from = set(), None, None
            self.waiting_since = time.monotonic()

    def integrate(self, tau: np.ndarray, u_fluid: np.ndarray) -> None:
        if self.k >= self.run.steps:
            self.finish(EXIT_DONE, f"finished at step {self.k}")
            return
        tau = self.model.applied_torque(tau)  # saturated at the effort limits
        x_next = self.model.step(self.x, tau, u_fluid, self.run.dt_ns / 1e9)
        reason = self.divergence(x_next)
        if reason:
            self.finish(EXIT_DIVERGED, f"diverged in the step from {self.k} to {self.k + 1}: "
                        f"{reason}; the state of step {self.k} is the last published")
            return
        self.x, self.effort = x_next, tau
        self.k += 1
        if self.velocity_watch is not None:
            self.velocity_watch.update(self.k * self.run.dt_ns / 1e9, x_next[self.n:])
        self.publish_step()
        if self.lost and not self.resumable and self.k >= self.safe_until_k:
            self.finish(EXIT_PEER_LOST, f"stopped at step {self.k} after the safe action")

    def divergence(self, x: np.ndarray) -> str:
        if not np.all(np.isfinite(x)):
            return "the state is not finite"
        speed = np.max(np.abs(x[self.n:]))
        if speed > self.sup.max_joint_speed:
            return f"joint speed {speed:.3g} rad/s beyond max_joint_speed"
        return ""

    def publish_step(self) -> None:
        sec, nanosec = divmod(self.k * self.run.dt_ns, 1_000_000_000)
        self.step_clock.set(self.k * self.run.dt_ns)
        q, dq = self.x[:self.n], self.x[self.n:]
        self.points = self.model.hydro_points(q)
        # What the peers wait for first: the controller the state, the ocean the time and
        # the points; the true parameters (read by the recorder alone) last.
        self.pub_joints.publish(self.pack_joints.pack(sec, nanosec, q, dq, self.effort))
        self.pub_clock.publish(cdr.clock(sec, nanosec))
        self.pub_points.publish(self.pack_points.pack(self.points))
        self.pub_actual.publish(self.pack_actual.pack(self.model.actual_parameters(q)))
        self.waiting_since = time.monotonic()
        self.progress.reach(self.k)

    # -- faults -------------------------------------------------------------------------

    def on_peer_timeout(self) -> None:
        """No answer for step k within its timeout: apply the safe action."""
        missing = [t for t in INPUTS if t not in self.inputs]
        self.lost = set(missing)
        self.commands_since_loss = 0
        self.safe_until_k = self.k + round(self.sup.safe_duration / self.run.dt)
        # A new ocean would count the steps from its own start, not from step 0, so only
        # a lost controller can be resumed from (a late but living ocean is fine).
        ocean_alive = all(self.subs[t].get_publisher_count() > 0 for t in self.ocean_answers)
        self.resumable = (self.sup.on_peer_loss == "resume"
                          and topics.EFFORT_COMMANDS in missing and ocean_alive)
        then = "resuming when the peers return" if self.resumable else "stopping"
        waited = answer_timeout(self.k, self.sup)
        self.get_logger().error(
            f"no {', '.join(missing)} for step {self.k} within {waited} s: "
            f"applying {self.sup.safe_action} at {self.sup.real_time_factor:g}x real time, "
            f"then {then}")
        self.held.update(self.inputs)
        self.inputs.clear()
        # Paced from now on, at real_time_factor: step k + 1 is due one period from now.
        self.pacer = Pacer(self.period, time.monotonic() - self.k * self.period)

    def peers_back(self) -> bool:
        """A lost controller is back: it has answered RESUME_SETTLE_STEPS paced steps.

        Answers, not graph counts: a killed peer's endpoints linger until their
        lease runs out, and a new one may match well before it answers.
        """
        return self.resumable and self.commands_since_loss >= RESUME_SETTLE_STEPS

    def finish(self, status: int, message: str) -> None:
        self.done, self.exit_status = True, status
        self.progress.close()
        log = self.get_logger().info if status == EXIT_DONE else self.get_logger().error
        log(message)
        for line in self.velocity_watch.report() if self.velocity_watch is not None else ():
            self.get_logger().warning(line)
        if self.pacer is not None and self.sup.timing == "realtime":
            s = self.pacer.summary()
            self.get_logger().info(
                f"lateness p50 {s['p50_ms']:.3f} ms, p99 {s['p99_ms']:.3f} ms, "
                f"max {s['max_ms']:.3f} ms; {s['late']} late steps ({s['late_pct']:.3f} %); "
                f"{s['missed']} slots missed after overruns and skipped (the schedule "
                f"slipped {s['missed'] * self.period * 1e3:.0f} ms), "
                f"{s['late_or_missed_pct']:.3f} % of slots late or missed")
            self.get_logger().info(f"commands: {self.ages.report()}")

    def wait_for_acks(self) -> None:
        """Hold the last messages until every reader has them (reliable QoS)."""
        wait_for_acks((self.pub_clock, self.pub_joints, self.pub_points, self.pub_actual,
                       self.pub_description, self.pub_robot_description), self.ack_timeout,
                      self.get_logger())


def log_what_step_0_waits_for(node: PlantNode) -> None:
    """While step 0 waits, log every WAIT_LOG_PERIOD_S what it waits for: the readers
    (min_subscriptions on /joint_states and /plant/hydro_points, one fewer on /clock and
    /plant/actual_parameters), the input publishers and, in answer mode, the answering
    nodes' reads of what they answer (PlantNode.answerers_not_listening)."""
    now = time.monotonic()
    since = node.__dict__.setdefault("_waiting_log", [now, now])  # [first, last said]
    if node.started or now - since[1] < WAIT_LOG_PERIOD_S:
        return
    since[1] = now
    missing = [f"{p.topic_name} has {p.get_subscription_count()} of {n} readers"
               for p, n in node.readers_needed.items() if not matched(node, p, n)]
    missing += [f"no publisher on {sub.topic_name}" for sub in node.subs.values()
                if sub.get_publisher_count() < 1]
    if node.input_mode == "answer":
        missing += node.answerers_not_listening()
    node.get_logger().info(f"waiting {now - since[0]:.0f} s to start: {'; '.join(missing)} "
                           "(min_subscriptions sets the readers needed)")


def run_declarations(n: int) -> list[Declared]:
    """RunParams's parameters, initial_q and initial_dq of n zeros by default."""
    return [(name, [0.0] * n if name.startswith("initial_") else default, d)
            for name, default, d in dataclass_declarations(RunParams, read_only=True)]


def declare_run(node: Node, n: int) -> RunParams:
    """RunParams from the node's parameters, initial_q and initial_dq of n zeros by default."""
    for declared in run_declarations(n):
        node.declare_parameter(*declared)
    return dataclass_from_node(node, RunParams, dataclass_names(RunParams))


def run_steps(node: PlantNode, executor: Executor) -> None:
    """Spin ``executor`` (``node`` and any others in it), the plant's tick between
    callbacks, until the run ends, the context shuts down or a stop is requested."""
    while node.context.ok() and not node.done and not stop_requested():
        executor.spin_once(timeout_sec=node.tick())


def _spin(node: PlantNode) -> int:
    executor = fast_executor(node.context)
    executor.add_node(node)
    run_steps(node, executor)
    return node.exit_status


def interrupted(node: PlantNode | None) -> int:
    """A stop by SIGINT or SIGTERM is clean (0); the log says the run was cut short."""
    if node is None:
        return EXIT_DONE
    if node.done:
        return node.exit_status
    node.progress.close()
    node.get_logger().info(f"interrupted at step {node.k} of {node.run.steps}: "
                           f"the run did not finish")
    node.done = True  # no further step, though an executor may still spin it (composed)
    return EXIT_DONE


def usage() -> str:
    """``plant --help``: what the plant is, and every parameter it declares."""
    return params.usage("plant", __doc__.split("\n\n")[0], [
        ("the plant's own parameters", [params.arm_declaration("plant"), *OWN.values()]),
        ("the run (RunParams)", run_declarations(2)),
        ("supervision (SupervisionParams)", params.dataclass_declarations(
            SupervisionParams, read_only=True)),
        ("the paper case's arm, with arm_description '' (ArmParams)",
         params.dataclass_declarations(paper_arm.ArmParams, read_only=True)),
    ])


def main(args=None) -> int:
    return run_node("plant", PlantNode, args, refused="plant: bad parameter", spin=_spin,
                    interrupted=interrupted, close=lambda node: node.progress.close(),
                    usage=usage)
