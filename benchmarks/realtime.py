"""The plant in real-time timing: lateness of its 1 kHz schedule, with the recorder on.

    .venv/bin/python benchmarks/realtime.py [--seconds 60] [--rate 1.0]

Starts recorder, ocean, controller and plant (timing:=realtime) as processes on
a private ROS domain, runs --seconds of sim time, and prints the plant's lateness
percentiles and its share of late steps (a step is late when it began after the
next step's deadline). Target (issue 3): p99 under 0.5 ms, under 0.1 % late.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

LIB = Path(sys.prefix) / "lib" / "uw_arm"
PARAMS = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"
LATENESS = re.compile(r"lateness p50 ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms; "
                      r"(\d+) late steps \(([\d.]+) %\)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="sim time to run")
    parser.add_argument("--rate", type=float, default=1.0, help="real-time factor")
    args = parser.parse_args()
    env = {**os.environ, "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "97"),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    steps = round(args.seconds * 1000)
    common = ["--ros-args", "--params-file", str(PARAMS)]
    with tempfile.TemporaryDirectory() as tmp:
        procs = [
            subprocess.Popen([LIB / "recorder", "--ros-args", "-p",
                              f"recorder:bag_path:={Path(tmp) / 'bag'}"], env=env),
            subprocess.Popen([LIB / "ocean", *common], env=env),
            subprocess.Popen([LIB / "controller", *common], env=env),
        ]
        # Safe action instead of a stop if the loop goes unstable when late.
        plant = subprocess.run(
            [LIB / "plant", *common, "-p", "plant:timing:=realtime",
             "-p", f"plant:real_time_factor:={args.rate}", "-p", f"plant:steps:={steps}",
             "-p", "plant:min_subscriptions:=2", "-p", "plant:max_joint_speed:=1000.0"],
            env=env, capture_output=True, text=True)
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        for proc in procs:
            proc.wait(timeout=60)
    found = LATENESS.search(plant.stderr)
    if not found:
        print(plant.stderr, file=sys.stderr)
        return 1
    p50, p99, worst, late, share = found.groups()
    print(f"real-time plant at {args.rate:g}x, {steps} steps of 1 ms, recorder on")
    print(f"  lateness p50 {p50} ms, p99 {p99} ms, max {worst} ms")
    print(f"  late steps   {late} ({share} %)   target: p99 < 0.5 ms, < 0.1 % late")
    return 0


if __name__ == "__main__":
    sys.exit(main())
