"""Lockstep steps/s across three network namespaces (veth links) against one host.

    .venv/bin/python benchmarks/netns.py [--steps 3000] [--runs 3]    (as root)

The topology is test/test_netns.py's: plant (+ recorder), ocean and controller
each in a namespace of its own, veth pairs to a bridge in a fourth, addresses
10.231.0.1-3/24 inside those namespaces only. Prints, for the paper case with
the recorder, the steps per wall second (the plant's "peers matched" to
"finished"):

- on one host on rmw_fastrtps's shared memory and UDPv4 (LOCALHOST discovery,
  ``UWARM_FASTDDS_TRANSPORT=shm``; the processes' data over shared memory);
- on one host as the graph normally runs (LOCALHOST discovery, the nodes' transport:
  UDPv4 alone, uw_arm_sim.graph.middleware);
- across the namespaces, discovery by SUBNET multicast, UDPv4 over the veths;
- across the namespaces, LOCALHOST with ROS_STATIC_PEERS (unicast discovery; shared
  memory between plant and recorder only, who share a namespace, test/test_netns.py);

and whether LOCALHOST discovery alone crosses (it does not: the plant waits).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from lockstep import bench_env, lockstep_run  # benchmarks/lockstep.py, beside this script

from uw_arm_sim.harness.lockstep import Graph
from uw_arm_sim.harness.netns import HOSTS, Netns, discovery_env, netns_unavailable


def localhost_crosses(tmp: Path, net: Netns, domain: int, wait_s: float = 15.0) -> bool:
    """Whether the plant matches its peers across the namespaces with LOCALHOST only."""
    env = bench_env(domain)
    graph = Graph(tmp / "localhost", "adaptive_robust", env, 10, prefix=net.exec_prefix)
    with graph:
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            if "peers matched" in graph.log("plant"):
                return True
            time.sleep(0.1)
    return False


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--domain", type=int, default=229)
    args = parser.parse_args()
    reason = netns_unavailable()
    if reason:
        print(f"network namespaces cannot be made here: {reason}")
        return 1
    print(f"lockstep, paper case with recorder, {args.steps} steps, median of {args.runs}; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    net = Netns().up()
    try:
        with tempfile.TemporaryDirectory(prefix="uwarm-netns-") as tmpdir:
            tmp = Path(tmpdir)
            d = args.domain
            variants = {
                "one host, shared memory + UDP (UWARM_FASTDDS_TRANSPORT=shm)": dict(
                    env=bench_env(d, UWARM_FASTDDS_TRANSPORT="shm")),
                "one host, UDPv4 alone (the nodes' default)": dict(env=bench_env(d)),
                "3 namespaces, SUBNET multicast discovery": dict(
                    env=discovery_env(bench_env(d), net, "subnet"), prefix=net.exec_prefix),
                "3 namespaces, LOCALHOST + ROS_STATIC_PEERS": dict(
                    env=discovery_env(bench_env(d), net, "static_peers"),
                    prefix=net.exec_prefix),
            }
            rates = {}
            for label, kwargs in variants.items():
                before = {h: net.rx_bytes(h) for h in HOSTS}
                runs = [lockstep_run(tmp, d, args.steps, **kwargs)["steps_per_s"]
                        for _ in range(args.runs)]
                over_veth = sum(net.rx_bytes(h) - before[h] for h in HOSTS)
                rates[label] = statistics.median(runs)
                each = ", ".join(f"{r:.0f}" for r in runs)
                print(f"  {label:44s} {rates[label]:6.0f} steps/s  (runs {each}; "
                      f"{over_veth / args.runs / args.steps:6.0f} B/step over the veths)",
                      flush=True)
            base = rates["one host, shared memory + UDP (default)"]
            for label, rate in rates.items():
                print(f"  {label:44s} {rate / base:5.2f} x one host")
            crosses = localhost_crosses(tmp, net, d)
            print("  LOCALHOST discovery alone across the namespaces: "
                  + ("crosses" if crosses else "does not cross (the plant never matched in 15 s)"))
    finally:
        net.down()
    return 0


if __name__ == "__main__":
    sys.exit(main())
