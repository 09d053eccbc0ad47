"""uwarm live BAG: a Foxglove WebSocket client subscribes and gets the bag's run.

The server runs in this process (a thread), on 127.0.0.1 and a free port; the client
speaks Foxglove's protocol with ``websockets``: it reads the advertised channels,
subscribes to the scene and the joint states and decodes what comes (JSON; the scene's
protobuf by the field numbers of the schema the server advertised).
"""
from __future__ import annotations

import base64
import json
import struct
import threading
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose
from viz_bags import pinocchio_points, write_run_bag
from websockets.sync.client import connect

from uw_arm_sim.bag import bagio
from uw_arm_sim.viz import live

STEPS = 60


def wire(buf: bytes) -> dict[int, list[object]]:
    """A protobuf message's fields: number -> values (varints as int, fixed64 as float,
    length-delimited as bytes)."""
    out: dict[int, list[object]] = {}
    i = 0

    def varint() -> int:
        nonlocal i
        shift = value = 0
        while True:
            b = buf[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return value

    while i < len(buf):
        key = varint()
        number, kind = key >> 3, key & 7
        if kind == 0:
            value: object = varint()
        elif kind == 1:
            value = struct.unpack_from("<d", buf, i)[0]
            i += 8
        elif kind == 2:
            n = varint()
            value = buf[i:i + n]
            i += n
        elif kind == 5:
            value = struct.unpack_from("<f", buf, i)[0]
            i += 4
        else:
            raise ValueError(f"wire type {kind}")
        out.setdefault(number, []).append(value)
    return out


def field_numbers(schema_b64: str) -> dict[str, dict[str, int]]:
    """message name -> field name -> number, from a FileDescriptorSet (descriptor.proto:
    file 1; FileDescriptorProto message_type 4, package 2; DescriptorProto name 1, field 2;
    FieldDescriptorProto name 1, number 3)."""
    out = {}
    for file in wire(base64.b64decode(schema_b64)).get(1, []):
        f = wire(file)
        package = f[2][0].decode() if 2 in f else ""
        for message in f.get(4, []):
            m = wire(message)
            fields = {wire(x)[1][0].decode(): wire(x)[3][0] for x in m.get(2, [])}
            out[f"{package}.{m[1][0].decode()}".lstrip(".")] = fields
    return out


def vector(buf: bytes, numbers: dict[str, int]) -> np.ndarray:
    v = wire(buf)  # proto3 leaves out zeros
    return np.array([v.get(numbers[c], [0.0])[0] for c in "xyz"])


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("live") / "run"
    return path, write_run_bag(path, "paper_case", STEPS)


def test_a_client_subscribes_and_receives_the_bags_scene_and_joint_states(bag):
    path, sim = bag
    stop, servers = threading.Event(), []
    thread = threading.Thread(target=live.serve_bag, args=(path, 0), kwargs=dict(
        speed=0.1, loop=True, stop=stop, on_start=servers.append), daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not servers and time.monotonic() < deadline:
        time.sleep(0.01)
    try:
        urdf = str(bagio.bag_arrays(path)["robot_description"])
        with connect(f"ws://{live.HOST}:{servers[0].port}",
                     subprotocols=["foxglove.sdk.v1"]) as ws:
            channels = {}
            while len(channels) < 5:
                msg = json.loads(ws.recv(timeout=10))
                if msg["op"] == "advertise":
                    channels |= {c["topic"]: c for c in msg["channels"]}
            assert {live.SCENE, live.JOINT_STATES, live.DESIRED, live.ESTIMATES,
                    live.ERROR} <= set(channels)
            scene_channel = channels[live.SCENE]
            assert scene_channel["schemaName"] == "foxglove.SceneUpdate"
            numbers = field_numbers(scene_channel["schema"])
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels[live.JOINT_STATES]["id"]},
                {"id": 2, "channelId": scene_channel["id"]}]}))
            joints, scenes = [], []
            while len(joints) < 20 or len(scenes) < 3:
                data = ws.recv(timeout=10)
                if isinstance(data, str):
                    continue
                assert data[0] == 1  # a message data frame
                sub, log_ns = struct.unpack_from("<IQ", data, 1)
                (joints if sub == 1 else scenes).append((log_ns, data[13:]))
    finally:
        stop.set()
        thread.join(10)
    assert not thread.is_alive()
    for log_ns, payload in joints:
        msg = json.loads(payload)
        k = round(log_ns / 1e6)  # 1 ms steps
        assert msg["t"] == pytest.approx(sim["t"][k], abs=1e-12)
        assert msg["name"] == ["joint1", "joint2"]
        # the bag's floats, carried through JSON's shortest round-trip repr: the same bits
        assert msg["position"] == [float(v) for v in sim["q"][k]]
        assert msg["velocity"] == [float(v) for v in sim["dq"][k]]
    entity, pose, vec3 = (numbers[f"foxglove.{m}"] for m in ("SceneEntity", "Pose",
                                                                 "Vector3"))
    sphere = numbers["foxglove.SpherePrimitive"]
    for log_ns, payload in scenes:
        k = round(log_ns / 1e6)
        entities = {wire(e)[entity["id"]][0].decode(): wire(e)
                    for e in wire(payload)[numbers["foxglove.SceneUpdate"]["entities"]]}
        assert {"links", "joints", "water", "surface"} <= set(entities)
        assert all(wire(e)[entity["frame_id"]][0] == b"world" for e in
                   wire(payload)[numbers["foxglove.SceneUpdate"]["entities"]])
        drawn = np.array([vector(wire(wire(s)[sphere["pose"]][0])[pose["position"]][0], vec3)
                          for s in entities["joints"][entity["spheres"]]])
        assert_allclose(drawn, pinocchio_points(urdf, sim["q"][k]), rtol=0, atol=1e-9)


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind((live.HOST, 0))
        return s.getsockname()[1]


@pytest.mark.process
def test_uwarm_live_serves_the_running_graph(tmp_path, ros_env, context):
    """``uwarm live`` beside a running graph: a client gets its joint states and scene,
    the joints where Pinocchio puts the arm at the state's stamp, and the bag's values.

    The graph starts once live's reader of /joint_states is seen on the domain: lockstep
    waits for no viewer, and a short run could end before a slow discovery matched it."""
    import subprocess
    import sys

    from graph_harness import spin_until
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from uw_arm_sim.graph import topics
    from uw_arm_sim.harness.lockstep import Graph
    from uw_arm_sim.harness.processes import Processes

    port = free_port()
    processes = Processes(ros_env)
    server = processes.start([sys.executable, "-m", "uw_arm_sim.cli", "live", "--port",
                              str(port)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    try:
        while "serving the running graph" not in (line := server.stderr.readline()):
            assert line, "uwarm live ended"
        watcher = Node("live_watcher", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(watcher)
        try:  # uwarm live's reader of /joint_states
            spin_until(executor, lambda: watcher.count_subscribers(topics.JOINT_STATES) >= 1,
                       deadline_s=60.0)
        finally:
            executor.shutdown()
            watcher.destroy_node()
        graph = Graph(tmp_path / "bag", "adaptive_robust", ros_env, steps=2500)
        joints, scenes = [], []
        with graph, connect(f"ws://{live.HOST}:{port}",
                            subprotocols=["foxglove.sdk.v1"]) as ws:
            channels: dict[str, dict] = {}
            deadline = time.monotonic() + 60
            while {live.SCENE, live.JOINT_STATES} - set(channels):
                assert time.monotonic() < deadline, channels
                msg = ws.recv(timeout=60)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    channels |= {c["topic"]: c for c in json.loads(msg)["channels"]}
            numbers = field_numbers(channels[live.SCENE]["schema"])
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels[live.JOINT_STATES]["id"]},
                {"id": 2, "channelId": channels[live.SCENE]["id"]}]}))
            while len(joints) < 3 or len(scenes) < 3:
                data = ws.recv(timeout=60)
                if isinstance(data, bytes):
                    sub, log_ns = struct.unpack_from("<IQ", data, 1)
                    (joints if sub == 1 else scenes).append((log_ns, data[13:]))
            assert not any(graph.finish(timeout=300).values())
    finally:
        processes.stop(grace=10.0)
    arrays = bagio.bag_arrays(graph.bag)
    step_of = {round(t * 1e9): k for k, t in enumerate(arrays["t"])}
    for log_ns, payload in joints:
        k = step_of[log_ns]
        assert json.loads(payload)["position"] == [float(v) for v in arrays["q"][k]]
    entity, pose = numbers["foxglove.SceneEntity"], numbers["foxglove.Pose"]
    sphere = numbers["foxglove.SpherePrimitive"]
    for log_ns, payload in scenes:
        k = step_of[log_ns]
        (joints_entity,) = [wire(e) for e in wire(payload)[
            numbers["foxglove.SceneUpdate"]["entities"]] if wire(e)[entity["id"]] == [b"joints"]]
        drawn = np.array([vector(wire(wire(s)[sphere["pose"]][0])[pose["position"]][0],
                                 numbers["foxglove.Vector3"])
                          for s in joints_entity[entity["spheres"]]])
        assert_allclose(drawn, pinocchio_points(str(arrays["robot_description"]),
                                                arrays["q"][k]), rtol=0, atol=1e-9)
