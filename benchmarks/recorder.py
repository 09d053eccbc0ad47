"""The highest message rate the recorder takes with no loss: ramp the rate until loss.

    .venv/bin/python benchmarks/recorder.py [--seconds 3] [--rates 250,500,...]

A source in this process publishes the graph's nine topics (the graph's QoS,
pre-serialized messages shaped like the paper case's, /clock and the JointStates
stamped by step) at R steps per second, 9 R messages per second, for
``--seconds``; the recorder (lib/uw_arm/recorder, as run.sh starts it, default
parameters) records them; then it is sent SIGINT, drains and closes, and its bag
is counted. For each R it prints the rate the source achieved, the messages
recorded and lost, how long after the last publish the bag was closed (the
drain ends 0.3 s after the last message comes), and the recorder's CPU per
message recorded (from the first publish to its exit). The ramp stops at the
first loss (or when the source itself cannot keep the rate).

Loss comes from the graph QoS's history (keep last topics.QOS_DEPTH = 10000 per
topic): a recorder more than that far behind has samples overwritten before it
takes them. A recorder merely slower than the source is not loss: it drains
the backlog after the stop, within drain_timeout_s (10 s).
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.convert import message_class
from uw_arm_sim.graph.qos import graph_qos

LIB = Path(sys.prefix) / "lib" / "uw_arm"
CLK_TCK = os.sysconf("SC_CLK_TCK")
STAMP = re.compile(r"\[(\d+\.\d+)\] \[recorder\]: closed")


def step_messages(k: int) -> dict[str, bytes]:
    """The nine topics' CDR for step k, sizes as in the paper case."""
    stamp = convert.stamp_from_ns(k * 1_000_000, Time)
    joints = JointState(name=list(topics.JOINT_NAMES), position=[0.1, 0.2], velocity=[0.3, 0.4],
                        effort=[1.0, 2.0])
    joints.header.stamp = stamp
    desired = JointState(name=list(topics.JOINT_NAMES), position=[0.1, 0.2], velocity=[0.3, 0.4])
    desired.header.stamp = stamp
    points = convert.multiarray_from_points(np.full((2, 3), 0.5), Float64MultiArray)
    five = convert.multiarray_from_vector(np.arange(5.0), convert.ESTIMATES_LABEL,
                                          Float64MultiArray)
    two = convert.multiarray_from_vector(np.arange(2.0), convert.EFFORT_LABEL, Float64MultiArray)
    msgs = {
        topics.CLOCK: Clock(clock=stamp), topics.JOINT_STATES: joints,
        topics.HYDRO_POINTS: points, topics.ACTUAL_PARAMETERS: five,
        topics.OCEAN_CURRENT: points, topics.OCEAN_WAVE_VELOCITY: points,
        topics.EFFORT_COMMANDS: two, topics.ESTIMATES: five,
        topics.DESIRED_JOINT_STATES: desired,
    }
    return {topic: serialize_message(msg) for topic, msg in msgs.items()}


def cpu_seconds(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK
    except OSError:
        return float("nan")


def one_rate(tmp: Path, domain: int, rate: float, seconds: float, context,
             recorder_params: list[str]) -> dict:
    steps = max(1, int(rate * seconds))
    bag = tmp / f"rate{int(rate)}"
    log = tmp / f"rate{int(rate)}.log"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with log.open("wb") as out:
        params = [a for p in [f"bag_path:={bag}", *recorder_params]
                  for a in ("-p", f"recorder:{p}")]
        recorder = subprocess.Popen([LIB / "recorder", "--ros-args", *params], env=env,
                                    stdout=out, stderr=subprocess.STDOUT)
    node = Node("rate_source", context=context)
    try:
        pubs = {t: node.create_publisher(message_class(topics.GRAPH_TOPICS[t]), t, graph_qos())
                for t in topics.GRAPH_TOPICS}
        data = [step_messages(k) for k in range(steps)]
        deadline = time.monotonic() + 60
        while min(p.get_subscription_count() for p in pubs.values()) < 1:
            if time.monotonic() > deadline:
                raise RuntimeError(f"recorder never matched: {log.read_text()}")
            time.sleep(0.01)
        cpu0 = cpu_seconds(recorder.pid)
        t0 = time.perf_counter()
        for k, msgs in enumerate(data):
            while time.perf_counter() < t0 + k / rate:
                pass
            for topic, raw in msgs.items():
                pubs[topic].publish(raw)
        t_last = time.time()
        achieved = steps / (time.perf_counter() - t0)
        recorder.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 120
        while True:  # wait4, not wait: its rusage is the recorder's CPU to the end
            pid, status, usage = os.wait4(recorder.pid, os.WNOHANG)
            if pid:
                recorder.returncode = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"recorder did not close: {log.read_text()}")
            time.sleep(0.01)
        cpu = usage.ru_utime + usage.ru_stime - cpu0
    finally:
        if recorder.poll() is None:
            recorder.kill()
        node.destroy_node()
    text = log.read_text()
    closed = STAMP.search(text)
    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    recorded = sum(counts.get(t, 0) for t in topics.GRAPH_TOPICS)
    return {
        "rate": rate, "achieved": achieved, "offered": 9 * steps, "recorded": recorded,
        "lost": 9 * steps - recorded, "exit": recorder.returncode,
        "close_lag_s": float(closed.group(1)) - t_last if closed else float("nan"),
        "cpu_us_per_msg": cpu / max(1, recorded) * 1e6,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rates", default="250,500,1000,2000,3000,4000,6000,8000",
                        help="steps/s to try, in order (9 messages a step)")
    parser.add_argument("--domain", type=int, default=231)
    parser.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                        help="a recorder parameter, e.g. drain_quiet_s:=2.0 (repeatable)")
    args = parser.parse_args()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=args.domain)
    print(f"recorder ramp: 9 topics, graph QoS, {args.seconds} s per rate; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'steps/s':>8} {'msgs/s':>8} {'achieved':>9} {'offered':>8} {'recorded':>9} "
          f"{'lost':>6} {'closed after':>13} {'recorder CPU':>13}")
    best = None
    try:
        with tempfile.TemporaryDirectory(prefix="uwarm-recbench-") as tmpdir:
            for rate in (float(r) for r in args.rates.split(",")):
                r = one_rate(Path(tmpdir), args.domain, rate, args.seconds, context, args.param)
                print(f"{rate:8.0f} {9 * rate:8.0f} {9 * r['achieved']:9.0f} {r['offered']:8d} "
                      f"{r['recorded']:9d} {r['lost']:6d} {r['close_lag_s']:11.2f} s "
                      f"{r['cpu_us_per_msg']:6.0f} us/msg", flush=True)
                if r["lost"]:
                    break
                if best is None or r["achieved"] > best["achieved"]:
                    best = r
                if r["achieved"] < 0.9 * rate:
                    print(f"  the source reached only {9 * r['achieved']:.0f} msgs/s: "
                          "the ramp ends here, bound by the publisher, not the recorder")
                    break
    finally:
        rclpy.try_shutdown(context=context)
    if best is not None:
        print(f"highest rate with no loss: {9 * best['achieved']:.0f} messages/s "
              f"({best['achieved']:.0f} graph steps/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
