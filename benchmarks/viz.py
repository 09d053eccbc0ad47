"""Lockstep speed of the process graph with and without the viz node (its markers recorded).

    .venv/bin/python benchmarks/viz.py [--steps 3000] [--runs 3] [--rate 30]

Prints steps per wall second of the paper case's graph (recorder on), timed in the plant
from "peers matched" to "finished" (benchmarks/lockstep.py), min / median / max of
--runs runs without and with the viz node (publishing /viz/markers at --rate Hz of wall
time, recorded), the ratio of the medians, and the markers each run with viz recorded.
The configurations run in alternation. On a shared machine figures vary run to run.
"""
from __future__ import annotations

import argparse
import signal
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from lockstep import bench_env, lockstep_run  # benchmarks/lockstep.py, beside this script

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.processes import LIB


def run(tmp: Path, domain: int, steps: int, viz_rate: float | None) -> tuple[float, int]:
    """(steps/s, markers recorded) of one run, the viz node started first if asked."""
    env = bench_env(domain)
    viz = None
    if viz_rate is not None:
        viz = subprocess.Popen([str(LIB / "viz"), "--ros-args", "-p", "use_sim_time:=true",
                                "-p", f"rate:={viz_rate}"], env=env, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        result = lockstep_run(tmp, domain, steps)
    finally:
        if viz is not None:
            viz.send_signal(signal.SIGINT)
            viz.wait(timeout=30)
    counts = bagio.bag_info(result["graph"].bag)["topics"]
    markers = sum(t["count"] for t in counts if t["name"] == topics.VIZ_MARKERS)
    return result["steps_per_s"], markers


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--rate", type=float, default=30.0, help="the viz node's rate, Hz")
    parser.add_argument("--domain", type=int, default=231, help="ROS domain (default 231)")
    args = parser.parse_args()
    rates: dict[str, list[float]] = {"without viz": [], "with viz": []}
    markers: list[int] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            for name, viz_rate in (("without viz", None), ("with viz", args.rate)):
                rate, n = run(Path(tmp) / f"{name.replace(' ', '_')}{i}", args.domain,
                              args.steps, viz_rate)
                rates[name].append(rate)
                if viz_rate is not None:
                    markers.append(n)
    for name, values in rates.items():
        print(f"{name:12s} steps/s  min {min(values):7.1f}  median "
              f"{statistics.median(values):7.1f}  max {max(values):7.1f}  ({len(values)} runs)")
    ratio = statistics.median(rates["with viz"]) / statistics.median(rates["without viz"])
    print(f"ratio with/without (medians): {ratio:.3f}")
    print(f"/viz/markers recorded per run with viz: {markers}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
