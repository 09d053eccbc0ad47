"""``uwarm live``: the running graph, or a bag, served to the Foxglove app (foxglove-sdk).

A WebSocket server on 127.0.0.1 (Foxglove's protocol; the app connects with "Open
connection" -> Foxglove WebSocket -> ws://localhost:8765) offers:

- ``/viz/scene`` (foxglove.SceneUpdate): the scene of uw_arm_sim.viz.markers, frame
  ``world``: links, joints, desired path and trail, water arrows, surface patch;
- ``/joint_states`` and ``/controller/desired_joint_states`` (JSON: t, name, position,
  velocity, effort), ``/controller/estimates`` (JSON: t and one field per estimated
  parameter) and ``/tracking_error`` (JSON: t, error_mm): plottable, e.g.
  ``/joint_states.position[0]``.

Messages are logged at their sim time (ns). A bag is played once a client subscribes,
at ``speed`` sim s per wall s, looping if asked; the scene at most ``rate`` times a
second of wall time, the other channels every step.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove import messages as fm
from foxglove.channels import SceneUpdateChannel

from uw_arm_sim.experiment.figures import estimate_names
from uw_arm_sim.viz import animation, markers, scene

HOST = "127.0.0.1"
SCENE = "/viz/scene"
JOINT_STATES = "/joint_states"
DESIRED = "/controller/desired_joint_states"
ESTIMATES = "/controller/estimates"
ERROR = "/tracking_error"

_JOINTS_SCHEMA = {"type": "object", "properties": {
    "t": {"type": "number"}, "name": {"type": "array", "items": {"type": "string"}},
    **{key: {"type": "array", "items": {"type": "number"}}
       for key in ("position", "velocity", "effort")}}}


def _vec(p: Any) -> fm.Vector3:
    return fm.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _point(p: Any) -> fm.Point3:
    return fm.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _pose(position: Any, orientation: Any = (0.0, 0.0, 0.0, 1.0)) -> fm.Pose:
    x, y, z, w = (float(v) for v in orientation)
    return fm.Pose(position=_vec(position), orientation=fm.Quaternion(x=x, y=y, z=z, w=w))


def _color(c: Sequence[float]) -> fm.Color:
    return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])


def _x_to(d: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of the shortest rotation taking +x onto ``d`` (a Foxglove arrow's axis)."""
    u = d / np.linalg.norm(d) if np.linalg.norm(d) > 0 else np.array([1.0, 0.0, 0.0])
    if u[0] < -1.0 + 1e-12:
        return np.array([0.0, 0.0, 1.0, 0.0])
    q = np.array([0.0, -u[2], u[1], 1.0 + u[0]])  # (x cross u, 1 + x.u)
    return q / np.linalg.norm(q)


def scene_update(specs: Sequence[markers.Marker], stamp_ns: int) -> fm.SceneUpdate:
    """The markers as a Foxglove SceneUpdate: one entity per namespace, frame ``world``."""
    stamp = fm.Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)
    groups: dict[str, dict[str, list[Any]]] = {}
    for m in specs:
        kinds = groups.setdefault(m.ns, {"cylinders": [], "spheres": [], "lines": [],
                                         "arrows": [], "triangles": []})
        if m.type == markers.CYLINDER:
            kinds["cylinders"].append(fm.CylinderPrimitive(
                pose=_pose(m.position, m.orientation), size=_vec(m.scale), bottom_scale=1.0,
                top_scale=1.0, color=_color(m.color)))
        elif m.type == markers.SPHERE_LIST:
            kinds["spheres"] += [fm.SpherePrimitive(pose=_pose(p), size=_vec(m.scale),
                                                    color=_color(m.color)) for p in m.points]
        elif m.type == markers.LINE_STRIP:
            kinds["lines"].append(fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip, pose=_pose((0, 0, 0)),
                thickness=float(m.scale[0]), points=[_point(p) for p in m.points],
                color=_color(m.color)))
        elif m.type == markers.ARROW:
            a, b = m.points
            length = float(np.linalg.norm(b - a))
            head = min(float(m.scale[2]), 0.5 * length)
            kinds["arrows"].append(fm.ArrowPrimitive(
                pose=_pose(a, _x_to(b - a)), shaft_length=length - head,
                shaft_diameter=float(m.scale[0]), head_length=head,
                head_diameter=float(m.scale[1]), color=_color(m.color)))
        elif m.type == markers.TRIANGLE_LIST:
            kinds["triangles"].append(fm.TriangleListPrimitive(
                pose=_pose((0, 0, 0)), points=[_point(p) for p in m.points],
                color=_color(m.color)))
    return fm.SceneUpdate(entities=[
        fm.SceneEntity(timestamp=stamp, frame_id=markers.FRAME, id=ns, **kinds)
        for ns, kinds in groups.items()])


class Channels:
    """The served channels, and what each message holds."""

    def __init__(self, estimates: Sequence[str], context: Any = None) -> None:
        kw = {} if context is None else {"context": context}
        self.scene = SceneUpdateChannel(SCENE, **kw)
        self.joints = foxglove.Channel(JOINT_STATES, schema=_JOINTS_SCHEMA,
                                       message_encoding="json", **kw)
        self.desired = foxglove.Channel(DESIRED, schema=_JOINTS_SCHEMA,
                                        message_encoding="json", **kw)
        self.estimates = foxglove.Channel(ESTIMATES, schema={"type": "object", "properties": {
            "t": {"type": "number"}, **{n: {"type": "number"} for n in estimates}}},
            message_encoding="json", **kw)
        self.error = foxglove.Channel(ERROR, schema={"type": "object", "properties": {
            "t": {"type": "number"}, "error_mm": {"type": "number"}}},
            message_encoding="json", **kw)

    @staticmethod
    def _log(channel: Any, ns: int, msg: dict[str, Any]) -> None:
        channel.log(json.dumps({"t": ns / 1e9, **msg}).encode(), log_time=ns)

    def log_joints(self, ns: int, names: Sequence[str], q: Any, dq: Any, effort: Any,
                   desired: bool = False) -> None:
        self._log(self.desired if desired else self.joints, ns, {
            "name": list(names), "position": [float(v) for v in q],
            "velocity": [float(v) for v in dq], "effort": [float(v) for v in effort]})

    def log_estimates(self, ns: int, names: Sequence[str], values: Any) -> None:
        self._log(self.estimates, ns, {n: float(v) for n, v in zip(names, values,
                                                                      strict=True)})

    def log_error(self, ns: int, error_m: float) -> None:
        if np.isfinite(error_m):
            self._log(self.error, ns, {"error_mm": 1e3 * float(error_m)})

    def log_scene(self, ns: int, specs: Sequence[markers.Marker]) -> None:
        self.scene.log(scene_update(specs, ns), log_time=ns)


class _FirstSubscriber(foxglove.websocket.ServerListener):  # type: ignore[misc]
    def __init__(self) -> None:
        self.subscribed = threading.Event()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.subscribed.set()


def start(port: int) -> tuple[Any, threading.Event]:
    """The server on 127.0.0.1:port (0: any free port) and the event of its first
    subscription."""
    listener = _FirstSubscriber()
    server = foxglove.start_server(name="uw_arm", host=HOST, port=port,
                                   server_listener=listener)
    return server, listener.subscribed


def play_bag(run: animation.Run, channels: Channels, speed: float, rate: float,
             stop: threading.Event, sleep: Callable[[float], None] = time.sleep) -> None:
    """Log the run's steps once, at ``speed`` sim s per wall s (scene at ``rate`` Hz)."""
    a, arm = run.arrays, run.arm
    names = [str(v) for v in a.get("joint_names", ())] or \
        list(arm.model.description.joint_names)
    t = run.t
    ns = np.round(t * 1e9).astype(np.int64)
    est = a.get("estimates")
    est_names = estimate_names(a)
    qd_row = {int(v): i for i, v in enumerate(np.round(a.get("t_desired", []) * 1e9))}
    speed_max = scene.max_water_speed(a)
    start_wall, last_scene = time.monotonic(), -np.inf
    for k in range(len(t)):
        if stop.is_set():
            return
        ahead = (t[k] - t[0]) / speed - (time.monotonic() - start_wall)
        if ahead > 0:
            sleep(ahead)
        channels.log_joints(int(ns[k]), names, a["q"][k], a["dq"][k], a["effort"][k])
        j = qd_row.get(int(ns[k]))
        if j is not None:
            channels.log_joints(int(ns[k]), names, a["qd"][j], a["dqd"][j],
                                np.zeros(len(names)), desired=True)
        if est is not None and k < len(est):
            channels.log_estimates(int(ns[k]), est_names, est[k])
        channels.log_error(int(ns[k]), float(run.error[k]))
        now = time.monotonic()
        if now - last_scene >= 1.0 / rate or k == len(t) - 1:
            last_scene = now
            begin = max(0, int(np.searchsorted(t, t[k] - 3.0)))
            channels.log_scene(int(ns[k]), markers.scene_markers(
                a["q"][k], arm, float(t[k]), run.ocean,
                desired_path=run.ee_desired[begin:j + 1] if j is not None else None,
                trail=run.ee[begin:k + 1], water=scene.water_velocity(a, k),
                water_scale=markers.arrow_scale(arm, speed_max)))


def serve_bag(bag: str | Path, port: int, *, speed: float = 1.0, rate: float = 30.0,
              loop: bool = False, allow_damaged: bool = False,
              stop: threading.Event | None = None,
              on_start: Callable[[Any], None] | None = None) -> int:
    """Serve a bag: play it once a client subscribes (again and again with ``loop``)
    until ``stop`` is set or, without ``loop``, it has played."""
    if speed <= 0:
        raise ValueError(f"--speed must be > 0 sim s per wall s, got {speed:g}")
    run = animation.load_run(Path(bag).name, bag, allow_damaged)
    stop = stop or threading.Event()
    server, subscribed = start(port)
    try:
        channels = Channels(estimate_names(run.arrays))
        if on_start is not None:
            on_start(server)
        while not stop.is_set() and not subscribed.wait(0.1):
            pass
        while not stop.is_set():
            play_bag(run, channels, speed, rate, stop)
            if not loop:
                break
    finally:
        server.stop()
    return 0


def serve_graph(port: int, ros_args: Sequence[str] = (), rate: float = 30.0,
                on_start: Callable[[Any], None] | None = None) -> int:
    """Serve the running graph: the viz node's scene and the latest joint states,
    estimates and tracking error, ``rate`` times a second of wall time, until Ctrl-C."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from uw_arm_sim.viz.node import LiveNode

    server, _ = start(port)
    rclpy.init(args=["uwarm-live", "--ros-args", *ros_args])
    node = None
    try:
        node = LiveNode(Channels, rate=rate)
        if on_start is not None:
            on_start(server)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        server.stop()
    return 0
