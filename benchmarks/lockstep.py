"""Lockstep speed of the process graph, beside a bare rclpy ping-pong, and where the time goes.

    .venv/bin/python benchmarks/lockstep.py [--steps 3000] [--runs 3] [--round-trips 3000]

Prints:

1. steps per wall second of the three node processes with the recorder (paper
   case), timed in the plant from "peers matched" to "finished" (its log
   stamps), min / median / max of --runs runs, and the CPU each process used per
   step over that window (/proc/<pid>/stat) beside its math (timed in one process)
   and per message it sends or takes, and each kind of thread's CPU and wake-ups a step
   (voluntary + involuntary context switches: python, the node's own; dds.shm, Fast
   DDS's shared-memory receiver; dds.ev, its event thread); also on Fast DDS's defaults
   (UWARM_FASTDDS_PROFILE=off, without the nodes' profile: the baseline of
   uw_arm_sim/graph/fastdds_profile.xml), on shared memory (UWARM_FASTDDS_TRANSPORT=shm:
   rmw_fastrtps's transports; the nodes' own are UDPv4 alone), with the recorder woken
   for every message (take_period_s 0, as before it took in turns), without the
   recorder, and with the processes pinned (plant and ocean on CPU 0, controller and
   recorder on CPU 1, the recorder at nice 19: uw_arm_sim.graph.realtime's options);
   and the four nodes in one process (``composed``, one executor, recorder on), with
   its CPU a step;
2. round trips per second of a bare ping-pong between two rclpy processes (the
   nodes' executor, Float64MultiArray of 2 doubles), with the graph's QoS
   (uw_arm_sim.graph.qos.graph_qos) and with rclpy's default QoS; rounds per second
   of the graph's message pattern with no work (three processes: the "hub"
   sends 4 messages, one peer answers 2 once it has 2, the other 3 once it has
   1), and the same with a fourth process that takes all nine topics as the recorder
   does (raw) and answers nothing: the middleware's bound for the graph with a
   recorder on this machine now; and the ratio of lockstep steps/s to ping-pong round
   trips/s and to that bound (issue 14's target: >= 1000 steps/s with the recorder,
   aiming for 1500). The pattern's processes load the nodes' Fast DDS profile too;
3. the parts of one step timed in one process (the math, building messages,
   serialization) and a cProfile of the plant process during a run, summed by
   kind (math / messages / publish / executor).

The configurations run in alternation. Run it on an otherwise idle machine: on a shared
one, figures vary run to run by up to a factor of two (docs/performance.md).
"""
from __future__ import annotations

import argparse
import os
import pstats
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from uw_arm_sim.graph import middleware
from uw_arm_sim.harness.lockstep import PARAMS, Graph
from uw_arm_sim.harness.processes import Processes, cpu_seconds, thread_stats

REPO = Path(__file__).resolve().parent.parent

PLANT_STAMP = re.compile(r"\[(\d+\.\d+)\] \[plant\]: (peers matched|finished)")


def bench_env(domain: int, **extra: str) -> dict[str, str]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.update(extra)
    return env


class CpuSampler(threading.Thread):
    """(wall time, {node: CPU s}) every ``period`` s while the graph runs, and each
    process's threads (thread_stats) every ``threads_every`` samples."""

    def __init__(self, graph: Graph, period: float = 0.02, threads_every: int = 10) -> None:
        super().__init__(daemon=True)
        self.graph, self.period, self.threads_every = graph, period, threads_every
        self.samples: list[tuple[float, dict[str, float]]] = []
        self.thread_samples: list[tuple[float, dict[str, dict]]] = []
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            now = time.time()
            cpu = {n: c for n, p in self.graph.procs.items()
                   if (c := cpu_seconds(p.pid)) is not None}
            self.samples.append((now, cpu))
            if len(self.samples) % self.threads_every == 1:
                self.thread_samples.append(
                    (now, {n: thread_stats(p.pid) for n, p in self.graph.procs.items()}))
            self.stop.wait(self.period)

    def at(self, t: float, node: str) -> float:
        """CPU s of ``node`` at wall time t (the last sample before it)."""
        before = [cpu[node] for when, cpu in self.samples if when <= t and node in cpu]
        return before[-1] if before else 0.0

    def last(self, node: str) -> float:
        return max((cpu.get(node, 0.0) for _, cpu in self.samples), default=0.0)

    def threads_per_step(self, start: float, end: float, steps_per_s: float
                         ) -> dict[str, dict[str, tuple[float, float, float]]]:
        """node -> thread kind -> (CPU us, voluntary, involuntary switches) per step,
        between the first and the last thread sample inside the window (start, end)."""
        inside = [(t, s) for t, s in self.thread_samples if start < t < end]
        if len(inside) < 2:
            return {}
        (t0, first), (t1, last) = inside[0], inside[-1]
        steps = (t1 - t0) * steps_per_s
        out: dict[str, dict[str, tuple[float, float, float]]] = {}
        for node, kinds in last.items():
            out[node] = {}
            for kind, (cpu, vol, invol) in kinds.items():
                c0, v0, i0 = first.get(node, {}).get(kind, (0.0, 0, 0))
                out[node][kind] = ((cpu - c0) / steps * 1e6, (vol - v0) / steps,
                                   (invol - i0) / steps)
        return out


def plant_window(log: str) -> tuple[float, float]:
    """Wall times (s since the epoch) of the plant's "peers matched" and "finished" in a
    log's text."""
    stamps = {what: float(t) for t, what in PLANT_STAMP.findall(log)}
    return stamps["peers matched"], stamps["finished"]


def lockstep_run(tmp: Path, domain: int, steps: int, recorder: bool = True,
                 executables: dict | None = None, env: dict | None = None,
                 prefix=lambda node: (), params: Path | None = None,
                 recorder_params: tuple[str, ...] = ()) -> dict:
    """One run: steps/s and CPU us/step of each node over the plant's window.

    ``params``: the nodes' parameter file (default: the paper case's);
    ``recorder_params``: the recorder's ("name:=value")."""
    more = {} if params is None else {"params": params}
    graph = Graph(tmp / f"run{domain}", "adaptive_robust", env or bench_env(domain), steps,
                  recorder=recorder, executables=executables, prefix=prefix,
                  recorder_params=recorder_params, **more)
    sampler = CpuSampler(graph)
    with graph:
        sampler.start()
        status = graph.finish(timeout=600)
        sampler.stop.set()
        sampler.join()
    if any(status.values()):
        raise RuntimeError(f"a node failed: {status}\n{graph.logs_tail()}")
    start, end = plant_window(graph.log("plant"))
    cpu = {}
    for node in graph.nodes:
        # The plant's samples end when it exits, shortly after "finished".
        used = (sampler.last(node) if node == "plant" else sampler.at(end, node)) \
            - sampler.at(start, node)
        cpu[node] = used / steps * 1e6
    rate = steps / (end - start)
    return {"steps_per_s": rate, "wall_s": end - start, "cpu_us": cpu,
            "threads": sampler.threads_per_step(start, end, rate), "graph": graph}


def composed_run(tmp: Path, domain: int, steps: int) -> dict:
    """One run of the four nodes in one process (``composed``): steps/s and its CPU
    us/step over the plant's window."""
    bag, log = tmp / f"composed{domain}", tmp / f"composed{domain}.log"
    processes = Processes(bench_env(domain))
    samples: list[tuple[float, float]] = []
    with log.open("wb") as out:
        proc = processes.start("composed", "--ros-args", "--params-file", str(PARAMS),
                               "-p", f"recorder:bag_path:={bag}", "-p", f"plant:steps:={steps}",
                               stdout=out, stderr=subprocess.STDOUT)
    try:
        while proc.poll() is None:
            if (used := cpu_seconds(proc.pid)) is not None:
                samples.append((time.time(), used))
            time.sleep(0.02)
    finally:
        processes.stop()
    text = log.read_text(errors="replace")
    if proc.returncode:
        raise RuntimeError(f"composed exited {proc.returncode}\n{text[-3000:]}")
    start, end = plant_window(text)

    def at(t: float) -> float:
        return max((c for when, c in samples if when <= t), default=0.0)

    return {"steps_per_s": steps / (end - start),
            "cpu_us": (at(end) - at(start)) / steps * 1e6}


# --- rounds of messages between processes: a bare ping-pong, and the graph's pattern ----

#: pattern -> role -> (topics it takes before answering, topics it answers with); the
#: hub starts each round and needs every answer before the next.
PATTERNS = {
    # a bare ping-pong between two processes
    "pingpong": {"hub": (("/bench/pong",), ("/bench/ping",)),
                 "pong": (("/bench/ping",), ("/bench/pong",))},
    # the lockstep's messages, no work: the hub is the plant's part
    "shape": {"hub": (("/bench/current", "/bench/wave", "/bench/effort"),
                      ("/bench/clock", "/bench/joints", "/bench/points", "/bench/actual")),
              "ocean": (("/bench/clock", "/bench/points"), ("/bench/current", "/bench/wave")),
              "controller": (("/bench/joints",),
                             ("/bench/effort", "/bench/estimates", "/bench/desired"))},
}
# the same with a recorder's part: it takes every topic (raw) and answers none
PATTERNS["recorded"] = {**PATTERNS["shape"], "sink": (
    tuple(t for _, answers in PATTERNS["shape"].values() for t in answers), ())}
ROLES = sorted({role for pattern in PATTERNS.values() for role in pattern})


def rounds_main(pattern: str, role: str, qos_name: str, n: int) -> int:
    """One process of a pattern (run as a process of its own); the hub prints the rate."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from uw_arm_sim.graph.qos import graph_qos
    from uw_arm_sim.graph.runtime import fast_executor

    middleware.choose_profile()  # the nodes' middleware, as run_node chooses it
    rclpy.init()
    node = Node(f"bench_{pattern}_{role}")
    qos = graph_qos() if qos_name == "graph" else QoSProfile(depth=10)
    types = {"/bench/clock": Clock, "/bench/joints": JointState, "/bench/desired": JointState}
    sample = {Clock: Clock(), JointState: JointState(
        name=["joint1", "joint2"], position=[0.1, 0.2], velocity=[0.3, 0.4], effort=[0.0, 0.0]),
        Float64MultiArray: Float64MultiArray(data=[0.5] * (2 if pattern == "pingpong" else 6))}
    takes, answers = PATTERNS[pattern][role]
    pubs = [node.create_publisher(types.get(t, Float64MultiArray), t, qos) for t in answers]
    msgs = [sample[types.get(t, Float64MultiArray)] for t in answers]
    got: set[str] = set()
    state = {"k": 0, "t0": 0.0, "t1": 0.0, "in_publish": 0.0}

    def answer() -> None:
        t = time.perf_counter()
        for pub, msg in zip(pubs, msgs, strict=True):
            pub.publish(msg)
        state["in_publish"] += time.perf_counter() - t

    def on_message(topic: str) -> None:
        got.add(topic)
        if len(got) < len(takes):
            return
        got.clear()
        if role == "hub":
            state["k"] += 1
            if state["k"] == n:
                state["t1"] = time.perf_counter()
                return
        answer()

    def readers(topic: str) -> int:
        return sum(1 for peer_takes, _ in PATTERNS[pattern].values() if topic in peer_takes)

    def matched() -> bool:  # every reader of this role's answers has matched its writer
        return all(pub.get_subscription_count() >= readers(pub.topic_name) for pub in pubs)

    def subscribe() -> list:
        return [node.create_subscription(types.get(t, Float64MultiArray), t,
                                         lambda _m, t=t: on_message(t), qos,
                                         raw=role == "sink") for t in takes]

    executor = fast_executor()
    executor.add_node(node)
    try:
        # Volatile topics: a peer listens only once its answers reach their readers, and
        # the hub starts once every writer of the round has matched (else the first
        # round can be lost and the hub waits forever).
        if role == "hub":
            subs = subscribe()
        while not matched():
            executor.spin_once(timeout_sec=0.01)
        if role != "hub":
            subscribe()
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            while min(sub.get_publisher_count() for sub in subs) < 1:
                executor.spin_once(timeout_sec=0.01)
            state["t0"] = time.perf_counter()
            answer()
            state["in_publish"] = 0.0
            while state["t1"] == 0.0:
                executor.spin_once(timeout_sec=1.0)
            per_publish = state["in_publish"] / max(1, (n - 1) * len(pubs)) * 1e6
            print(f"round_trips_per_s {n / (state['t1'] - state['t0']):.1f} "
                  f"publish_us {per_publish:.1f}", flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # the hub is done: rounds() ends its peers with SIGINT
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def rounds(pattern: str, domain: int, n: int, qos_name: str = "graph") -> tuple[float, float]:
    """(rounds/s, us in one publish() call of the hub) of a pattern across processes."""
    env = bench_env(domain)
    me = [sys.executable, __file__, "--pattern", pattern, "--qos", qos_name,
          "--round-trips", str(n), "--role"]
    peers = [subprocess.Popen([*me, role], env=env) for role in PATTERNS[pattern] if role != "hub"]
    try:
        out = subprocess.run([*me, "hub"], env=env, capture_output=True, text=True,
                             timeout=300)
    finally:
        for peer in peers:
            peer.send_signal(2)
            peer.wait(timeout=30)
    match = re.search(r"round_trips_per_s ([\d.]+) publish_us ([\d.]+)", out.stdout)
    if not match:
        raise RuntimeError(f"{pattern} hub failed: {out.stdout}{out.stderr}")
    return float(match.group(1)), float(match.group(2))


# --- the parts of a step -------------------------------------------------------------------

def per_call_us(fn, n: int = 2000) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


#: Messages each process handles a step (in + out, the contract's 9 a step; /clock is
#: read by the ocean and the recorder, and by every node that runs on use_sim_time).
MESSAGES = {"plant": 4 + 3, "ocean": 2 + 2, "controller": 1 + 3, "recorder": 9}


def math_per_step() -> dict[str, float]:
    """us of each process's math a step (one process, no DDS), the paper case."""
    parts = step_parts()
    return {"plant": parts["plant: RK4 step"] + parts["plant: hydro points + actual parameters"],
            "ocean": parts["ocean: current + waves"],
            "controller": parts["controller: law step + desired"]}


def step_parts() -> dict[str, float]:
    """us per call of what one lockstep step does, in one process (no DDS)."""
    import numpy as np
    from builtin_interfaces.msg import Time
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from uw_arm_controller import law
    from uw_arm_sim.experiment.scenario import load_scenario
    from uw_arm_sim.graph import cdr, convert, topics
    from uw_arm_sim.model import paper_arm
    from uw_arm_sim.plant.model import PaperPlant
    from uw_ocean_env import ocean

    sc = load_scenario(REPO / "config" / "paper_case.yaml")
    x = np.array([0.1, 0.2, 0.3, 0.4])
    tau, u = np.array([1.0, 2.0]), np.full((2, 3), 0.1)
    a_hat = np.asarray(sc.controller.a_hat0, dtype=float)
    pts = paper_arm.hydro_points(x[:2], sc.arm)
    plant = PaperPlant(sc.arm)  # its step: paper_kernels.step, compiled

    def joint_state() -> JointState:
        js = JointState(name=list(topics.JOINT_NAMES))
        js.header.stamp = convert.stamp_from_ns(5_000_000, Time)
        js.position, js.velocity, js.effort = x[:2].tolist(), x[2:].tolist(), tau.tolist()
        return js

    js = joint_state()
    fa = convert.multiarray_from_points(pts, Float64MultiArray)
    js_bytes, fa_bytes = serialize_message(js), serialize_message(fa)
    packer, points_packer = cdr.JointStatePacker(topics.JOINT_NAMES), cdr.points_packer(2)
    js_reader, points_reader = (cdr.JointStateReader(topics.JOINT_NAMES),
                                cdr.MultiArrayReader(points_packer, 6))
    js_packed, pts_packed = packer.pack(0, 5_000_000, x[:2], x[2:], tau), points_packer.pack(pts)
    return {
        "plant: RK4 step": per_call_us(lambda: plant.step(x, tau, u, 0.001)),
        "plant: hydro points + actual parameters": per_call_us(
            lambda: (paper_arm.hydro_points(x[:2], sc.arm),
                     paper_arm.actual_parameters(x[:2], sc.arm))),
        "plant: build its 4 messages": per_call_us(lambda: (
            Clock(clock=convert.stamp_from_ns(5_000_000, Time)), joint_state(),
            convert.multiarray_from_points(pts, Float64MultiArray),
            convert.multiarray_from_vector(a_hat, convert.ESTIMATES_LABEL, Float64MultiArray))),
        "ocean: current + waves": per_call_us(
            lambda: (ocean.uniform_current(pts, np.array([0.5, 0.0, 0.0])),
                     ocean.wave_velocity(pts, 0.5, sc.ocean))),
        "controller: law step + desired": per_call_us(
            lambda: (law.step(a_hat, 0.5, x[:2], x[2:], 0.001, sc.controller),
                     law.desired_trajectory(0.5))),
        "serialize JointState": per_call_us(lambda: serialize_message(js)),
        "serialize Float64MultiArray (points)": per_call_us(lambda: serialize_message(fa)),
        "deserialize JointState": per_call_us(lambda: deserialize_message(js_bytes, JointState)),
        "deserialize Float64MultiArray": per_call_us(
            lambda: deserialize_message(fa_bytes, Float64MultiArray)),
        "points_from_multiarray (checks)": per_call_us(lambda: convert.points_from_multiarray(fa)),
        "cdr: pack JointState (the nodes' way)": per_call_us(
            lambda: packer.pack(0, 5_000_000, x[:2], x[2:], tau)),
        "cdr: pack points": per_call_us(lambda: points_packer.pack(pts)),
        "cdr: parse JointState": per_call_us(lambda: cdr.parse_joint_state(js_bytes)),
        "cdr: parse points + checks": per_call_us(
            lambda: convert.points_from_multiarray(cdr.parse_multiarray(fa_bytes))),
        # what the nodes do with their peers' bytes: the layout compared, the data read
        "cdr: read JointState in its layout": per_call_us(lambda: js_reader.read(js_packed)),
        "cdr: read points in their layout": per_call_us(lambda: points_reader.data(pts_packed)),
    }


def rk4_step_timings(repeats: int = 7, n: int = 2000) -> dict[str, list[float]]:
    """us per call of the plant's RK4 step, numpy (paper_arm.step, the reference) and
    compiled (PaperPlant.step: paper_kernels.step), in one run:
    ``repeats`` timeit repeats of ``n`` calls each, sorted."""
    import timeit

    import numpy as np

    from uw_arm_sim.experiment.scenario import load_scenario
    from uw_arm_sim.model import paper_arm
    from uw_arm_sim.plant.model import PaperPlant

    sc = load_scenario(REPO / "config" / "paper_case.yaml")
    plant = PaperPlant(sc.arm)
    x, tau, u = np.array([0.1, 0.2, 0.3, 0.4]), np.array([1.0, 2.0]), np.full((2, 3), 0.1)
    fns = {"numpy paper_arm.step": lambda: paper_arm.step(x, tau, u, 0.001, sc.arm),
           "compiled PaperPlant.step": lambda: plant.step(x, tau, u, 0.001)}
    # numpy's bits follow the OpenBLAS kernel it runs (test/test_paper_one_arm.py)
    rng = np.random.default_rng(14)
    states = [(np.concatenate((rng.uniform(-4, 4, 2), rng.uniform(-6, 6, 2))),
               rng.uniform(-300, 300, 2), rng.uniform(-2, 2, (2, 3))) for _ in range(1000)]
    same = sum(np.array_equal(paper_arm.step(*state, 0.001, sc.arm), plant.step(*state, 0.001))
               for state in states)
    print(f"  plant RK4 step, compiled and numpy the same bits in {same} of 1000 random states "
          f"(OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', 'unset')})")
    return {name: sorted(t / n * 1e6 for t in timeit.repeat(fn, repeat=repeats, number=n))
            for name, fn in fns.items()}


PROFILED_PLANT = (
    "import cProfile, sys; sys.argv[0] = 'plant'; from uw_arm_sim.plant.node import main; "
    "p = cProfile.Profile(); p.enable(); rc = main(); p.disable(); "
    "p.dump_stats(sys.argv.pop(1)); sys.exit(rc)"
)

KINDS = (  # (kind, fragments of "file:line(function)" whose own time it sums), first match
    ("end-of-run wait for acks (not per step)", ("wait_for_all_acked",)),
    ("waiting in spin_once (peers' turn; take, deserialize)", ("_rclpy_pybind11.spin_once",)),
    ("publish (serialize + DDS write, C++)", ("_rclpy_pybind11.publish",)),
    ("math (uw_arm_sim/model/paper_arm.py, paper_kernels.py, numpy)",
     ("uw_arm_sim/model/paper_arm.py", "uw_arm_sim/model/paper_kernels.py", "numpy")),
    ("messages (rosidl classes, convert.py)", ("_msg/_", "/msg/_", "uw_arm_sim/graph/convert.py")),
    ("node logic (node.py, supervision, pacing)", ("uw_arm_sim/plant/node.py", "supervision.py",
                                                   "pacing.py", "runtime.py")),
    ("rclpy Python (publisher, executor glue)", ("rclpy/",)),
)


def plant_profile(tmp: Path, domain: int, steps: int) -> tuple[float, list[tuple[str, float]],
                                                                 list[str]]:
    prof = tmp / "paper_arm.prof"
    run = lockstep_run(tmp, domain, steps, executables={
        "plant": [sys.executable, "-c", PROFILED_PLANT, str(prof)]})
    stats = pstats.Stats(str(prof))
    total = stats.total_tt
    sums = dict.fromkeys([k for k, _ in KINDS], 0.0)
    rest = 0.0
    rows = []
    for (file, line, func), (_, _, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        where = f"{file}:{line}({func})"
        rows.append((tt, ct, where))
        for kind, fragments in KINDS:
            if any(f in where for f in fragments):
                sums[kind] += tt
                break
        else:
            rest += tt
    rows.sort(reverse=True)
    top = [f"{tt / steps * 1e6:8.1f} {ct / steps * 1e6:9.1f}  {where[-80:]}"
           for tt, ct, where in rows[:15]]
    total -= sums[KINDS[0][0]]
    table = [(k, v / steps * 1e6) for k, v in sums.items()]
    table.append(("other Python", rest / steps * 1e6))
    return total / steps * 1e6, table, top + [f"(profiled run: {run['steps_per_s']:.0f} steps/s)"]


def print_threads(runs: list[dict]) -> None:
    """Each process's threads a step (medians over the runs): CPU and wake-ups."""
    nodes = [n for n in runs[0]["threads"] if all(n in r["threads"] for r in runs)]
    for node in nodes:
        kinds = [k for k in runs[0]["threads"][node]
                 if all(k in r["threads"][node] for r in runs)]
        parts = []
        for kind in kinds:
            cpu, vol, invol = (statistics.median(r["threads"][node][kind][i] for r in runs)
                               for i in range(3))
            if cpu >= 5.0 or vol >= 0.1:
                parts.append(f"{kind} {cpu:.0f} us {vol:.1f}+{invol:.1f}")
        print(f"      {node:10s} threads: " + ", ".join(parts))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--round-trips", type=int, default=3000)
    parser.add_argument("--domain", type=int, default=230, help="ROS domain (default 230)")
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)
    parser.add_argument("--pattern", choices=sorted(PATTERNS), help=argparse.SUPPRESS)
    parser.add_argument("--qos", default="graph", help=argparse.SUPPRESS)
    parser.add_argument("--no-profile", action="store_true", help="skip the cProfile run")
    parser.add_argument("--arm-params", type=Path, action="append", default=[],
                        help="also run the graph on this parameter file (a described arm, "
                        "e.g. config/three_link.yaml), with recorder, unpinned and pinned")
    args = parser.parse_args()
    if args.role:
        return rounds_main(args.pattern, args.role, args.qos, args.round_trips)

    with tempfile.TemporaryDirectory(prefix="uwarm-bench-") as tmpdir:
        tmp = Path(tmpdir)
        print(f"lockstep, paper case, {args.steps} steps, {args.runs} runs each "
              f"(2 cores here: {os.cpu_count()})")
        results = {}
        pinned = {"UWARM_CPUS_PLANT": "0", "UWARM_CPUS_OCEAN": "0",
                  "UWARM_CPUS_CONTROLLER": "1", "UWARM_CPUS_RECORDER": "1",
                  "UWARM_NICE_RECORDER": "-10"}
        # The recorder woken for every message (take_period_s 0) instead of taking in turns.
        each = ("take_period_s:=0.0",)
        # Fast DDS's defaults instead of the nodes' profile (uw_arm_sim.graph.middleware).
        defaults = {middleware.SWITCH: "off"}
        # rmw_fastrtps's shared memory and UDPv4, the transports before the nodes took
        # UDPv4 alone (uw_arm_sim.graph.middleware, docs/faults.md)
        shm = {middleware.TRANSPORT: "shm"}
        configs = [("with recorder", True, {}, None, ()),
                   ("on Fast DDS's defaults", True, defaults, None, ()),
                   ("on shared memory", True, shm, None, ()),
                   ("recorder woken per message", True, {}, None, each),
                   ("without recorder", False, {}, None, ()),
                   ("with recorder, pinned", True, pinned, None, ())]
        for path in args.arm_params:
            configs += [(f"{path.stem}, with recorder", True, {}, path.resolve(), ()),
                        (f"{path.stem}, with recorder, pinned", True, pinned, path.resolve(),
                         ())]
        math_us = math_per_step()
        # In alternation, so that the machine's drift falls on every configuration alike.
        all_runs: dict[str, list[dict]] = {label: [] for label, *_ in configs}
        composed: list[dict] = []
        for _ in range(args.runs):
            for label, recorder, extra, params, rec_params in configs:
                all_runs[label].append(lockstep_run(
                    tmp, args.domain, args.steps, recorder=recorder,
                    env=bench_env(args.domain, **extra), params=params,
                    recorder_params=rec_params))
            composed.append(composed_run(tmp, args.domain, args.steps))
        for label, _, extra, params, rec_params in configs:
            runs = all_runs[label]
            rates = sorted(r["steps_per_s"] for r in runs)
            rate = statistics.median(rates)
            results[label] = rate
            cpu = {n: statistics.median(r["cpu_us"][n] for r in runs) for n in runs[0]["cpu_us"]}
            busy = sum(cpu.values())
            print(f"  {label:26s} {rate:7.0f} steps/s median ({1e6 / rate:5.0f} us/step); "
                  f"min {rates[0]:.0f}, max {rates[-1]:.0f}")
            print(f"    {'CPU per step':>26s} {'math':>6s} {'messages':>8s} {'per message':>11s}")
            for node, used in cpu.items():
                count = MESSAGES[node]
                mine = math_us.get(node, 0.0) if params is None else 0.0  # the paper case's
                print(f"    {node:12s} {used:8.0f} us {mine:6.0f} {count:8d} "
                      f"{(used - mine) / count:8.0f} us")
            print_threads(runs)
            print(f"    sum {busy:.0f} us = {busy * rate / 1e6:.2f} cores busy; CPU bound: "
                  f"{os.cpu_count()} cores / {busy:.0f} us = at most "
                  f"{(os.cpu_count() or 1) * 1e6 / busy:.0f} steps/s")
            if extra or rec_params:
                print("    (" + ", ".join([*(f"{k}={v}" for k, v in extra.items()),
                                          *(f"recorder {p}" for p in rec_params)]) + ")")

        rates = sorted(r["steps_per_s"] for r in composed)
        results["composed"] = statistics.median(rates)
        print(f"  {'composed (one process)':26s} {results['composed']:7.0f} steps/s median "
              f"({1e6 / results['composed']:5.0f} us/step); min {rates[0]:.0f}, max "
              f"{rates[-1]:.0f}; CPU per step "
              f"{statistics.median(r['cpu_us'] for r in composed):.0f} us, the four nodes "
              "on one executor (ros2 run uw_arm composed)")

        print(f"ping-pong, {args.round_trips} round trips, 2 processes")
        pp = {}
        for qos_name in ("graph", "default"):
            runs = [rounds("pingpong", args.domain, args.round_trips, qos_name)
                    for _ in range(args.runs)]
            pp[qos_name] = statistics.median(r for r, _ in runs)
            publish_us = statistics.median(u for _, u in runs)
            print(f"  {qos_name:8s} QoS {pp[qos_name]:7.0f} round trips/s "
                  f"({1e6 / pp[qos_name]:5.0f} us each; {publish_us:.0f} us in publish())")
        shaped = statistics.median(rounds("shape", args.domain, args.round_trips)[0]
                                   for _ in range(args.runs))
        print(f"  the graph's pattern (3 processes: 4 messages out, 2 + 3 back a round, "
              f"graph QoS, no math) {shaped:7.0f} rounds/s")
        recorded = statistics.median(rounds("recorded", args.domain, args.round_trips)[0]
                                     for _ in range(args.runs))
        print(f"  the same with a recorder's part (a 4th process takes all 9 topics raw) "
              f"{recorded:7.0f} rounds/s")
        lock = results["with recorder"]
        print(f"ratio lockstep without recorder / the graph's pattern: "
              f"{results['without recorder'] / shaped:.2f}")
        print(f"ratio lockstep with recorder / the pattern with a recorder's part: "
              f"{lock / recorded:.2f} (pinned: "
              f"{results['with recorder, pinned'] / recorded:.2f})")
        print(f"ratio lockstep (with recorder) / ping-pong (graph QoS): {lock / pp['graph']:.2f}"
              f" (pinned: {results['with recorder, pinned'] / pp['graph']:.2f}); "
              f"steps/s target >= 1000 (issue 14): "
              f"{'met' if max(lock, results['with recorder, pinned']) >= 1000 else 'NOT met'}")
        print(f"ratio composed (one process) / ping-pong (graph QoS): "
              f"{results['composed'] / pp['graph']:.2f}; / lockstep with recorder: "
              f"{results['composed'] / lock:.2f}")

        print("parts of a step, one process, us per call:")
        for name, us in step_parts().items():
            print(f"  {name:42s} {us:7.1f}")
        print("  plant: RK4 step, min / median / max of 7 x 2000 calls, us:")
        for name, t in rk4_step_timings().items():
            print(f"    {name:40s} {t[0]:7.1f} {statistics.median(t):7.1f} {t[-1]:7.1f}")
        if not args.no_profile:
            total, table, top = plant_profile(tmp, args.domain, args.steps)
            print(f"cProfile of the plant process: {total:.0f} us/step of profiled wall time "
                  "(cProfile slows Python code ~3x; compare the parts above)")
            for kind, us in table:
                print(f"  {kind:44s} {us:7.1f} us/step")
            print("  top functions by own time (us/step own, cumulative):")
            for line in top:
                print("   " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
