"""Held-recorder runs: does the bag lose a message, and is every loss a failed run?

    .venv/bin/python benchmarks/faults.py [--runs 200] [--steps 2000] [--seed 1]
        [--transport udp|shm] [--speed-runs 0]

Each run is the paper case's lockstep graph (recorder, ocean, controller, plant: the
package's harness, uw_arm_sim.harness.lockstep, as run.sh starts them) for ``--steps`` steps.
Once the plant has matched its peers, after a seeded random 0.1-0.6 s, the recorder is
stopped (SIGSTOP) for a seeded random 1.5-3 s, then continued (SIGCONT); once the plant
has finished, every other node is Ctrl-C'd as run.sh stops them. A run lost messages if
any graph topic of its bag holds fewer than the run's steps + 1; it was detected as a
failed run if the bag says so (``python -m uw_arm_sim.bag.integrity``: the recorder's
verdict, or damage) or a node exited non-zero. Prints one line a run that lost or
failed, then runs, losses, failed runs detected, and losses not detected (the figure
that must be 0).

``--transport`` is the variable the nodes read (uw_arm_sim.graph.middleware): ``udp``,
the shipped default (UDPv4 alone), or ``shm`` (rmw_fastrtps's shared memory and UDPv4,
the default before). ``--speed-runs N`` first times N unheld runs of each, alternated,
and prints their steps/s (min / median / max) and the ratio udp / shm.
"""
from __future__ import annotations

import argparse
import random
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))

from lockstep import bench_env, plant_window  # noqa: E402

from uw_arm_sim.bag import integrity  # noqa: E402
from uw_arm_sim.graph import middleware  # noqa: E402
from uw_arm_sim.harness.lockstep import Graph, topic_counts  # noqa: E402

#: s after the plant matched its peers before the hold; s the recorder is held
START_S, HOLD_S = (0.1, 0.6), (1.5, 3.0)


def env_of(domain: int, transport: str) -> dict[str, str]:
    return bench_env(domain, **{middleware.TRANSPORT: transport})


def held_run(tmp: Path, domain: int, steps: int, transport: str, rng: random.Random
             ) -> dict:
    """One held-recorder run: what it lost, whether it ended as a failed run."""
    start_s, hold_s = rng.uniform(*START_S), rng.uniform(*HOLD_S)
    graph = Graph(tmp / "bag", "adaptive_robust", env_of(domain, transport), steps)
    with graph:
        graph.wait_for_log("plant", "peers matched", timeout=120)
        time.sleep(start_s)
        graph.signal("recorder", signal.SIGSTOP)
        try:
            time.sleep(hold_s)
        finally:
            graph.signal("recorder", signal.SIGCONT)
        status = graph.finish(timeout=300)
    counts = topic_counts(graph.bag) if (graph.bag / "metadata.yaml").exists() else {}
    short = {t: n for t, n in counts.items() if n < steps + 1} if counts else {"(no bag)": 0}
    report = integrity.check_bag(graph.bag) if counts else None
    failed = any(status.values()) or report is None or report.refused
    why = report.incomplete_line() if report is not None and report.incomplete else \
        ("damaged" if report is not None and report.damaged else f"exit statuses {status}")
    return {"start_s": start_s, "hold_s": hold_s, "short": short, "failed": failed,
            "why": why if failed else ""}


def timed_run(tmp: Path, domain: int, steps: int, transport: str) -> float:
    """Steps/s of one unheld run, over the plant's window (peers matched to finished)."""
    graph = Graph(tmp / "speed", "adaptive_robust", env_of(domain, transport), steps)
    with graph:
        status = graph.finish(timeout=300)
    if any(status.values()):
        raise RuntimeError(f"a node failed: {status}\n{graph.logs_tail()}")
    start, end = plant_window(graph.log("plant"))
    return steps / (end - start)


def spread(values: list[float]) -> str:
    return f"{min(values):,.0f} / {statistics.median(values):,.0f} / {max(values):,.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--transport", choices=("udp", "shm"), default="udp")
    parser.add_argument("--speed-runs", type=int, default=0)
    parser.add_argument("--speed-steps", type=int, default=3000)
    parser.add_argument("--domain", type=int, default=231, help="ROS domain (default 231)")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="uw_arm_faults_") as tmp_dir:
        tmp = Path(tmp_dir)
        if args.speed_runs:
            rates: dict[str, list[float]] = {"udp": [], "shm": []}
            for _ in range(args.speed_runs):  # alternated: the machine's drift falls alike
                for transport in rates:
                    rates[transport].append(timed_run(tmp, args.domain, args.speed_steps,
                                                      transport))
            for transport, values in rates.items():
                print(f"unheld, {transport}: {spread(values)} steps/s (min / median / max "
                      f"of {len(values)}, {args.speed_steps} steps)")
            ratio = statistics.median(rates["udp"]) / statistics.median(rates["shm"])
            print(f"udp / shm (medians): {ratio:.2f}", flush=True)
        losses = detected = missed = failed = 0
        began = time.monotonic()
        for i in range(args.runs):
            run = held_run(tmp, args.domain, args.steps, args.transport, rng)
            lost = bool(run["short"])
            losses += lost
            failed += run["failed"]
            detected += lost and run["failed"]
            missed += lost and not run["failed"]
            if lost or run["failed"]:
                verdict = f"failed: {run['why']}" if run["failed"] else "NOT detected"
                print(f"run {i}: held {run['hold_s']:.2f} s from {run['start_s']:.2f} s: "
                      f"short {run['short']}; {verdict}", flush=True)
            if (i + 1) % 10 == 0:
                print(f"[{i + 1} runs, {time.monotonic() - began:.0f} s] losses {losses}, "
                      f"failed runs detected {failed}, losses not detected {missed}",
                      flush=True)
        print(f"transport {args.transport}, {args.steps} steps, seed {args.seed}: "
              f"runs {args.runs}, runs that lost messages {losses}, failed runs detected "
              f"{failed} ({detected} of the losses), losses not detected {missed}")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
