"""Benchmark: closed-loop arm-steps per second for N = 1, 100, 10,000 arms in one call.

Each arm has its own gains, current, waves and added mass/drag (a seeded Monte
Carlo batch, as ``uwarm sweep`` runs it); one closed-loop step is MODEL.md 6 for
all N at once: centroids, ocean, controller, one RK4 plant step (N > 1: one call of
the compiled kernel ``paper_kernels.closed_loop_step``; N = 1: numpy, as a node). The
baseline, measured in the same run, is N = 1: N separate single-arm runs.

Each configuration runs in a fresh process, REPEATS times, in alternation; the
medians and the best runs are printed (on a shared machine the best run is the one
least disturbed by other work; the load average is printed too). "2 cores" splits
the 10,000 arms over two processes (they share nothing; the wall time from a common
start to the last one done counts).
A breakdown then times the parts of one step at the per-process batch size: the
numpy reference's parts and the whole compiled step.

    .venv/bin/python benchmarks/batched.py [--repeats 5] [--steps 200]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TARGET = 2.5e6  #: arm-steps/s at N = 10,000 on 2 cores (issue 14)
#: glibc: keep freed memory instead of returning it to the kernel after each temporary
MALLOC_ENV = {"MALLOC_TRIM_THRESHOLD_": str(1 << 30), "MALLOC_TOP_PAD_": str(1 << 26),
              "MALLOC_MMAP_THRESHOLD_": str(1 << 30)}


def batch(n: int, seed: int = 7):  # -> (Scenario, x0)
    from uw_arm_sim.experiment.scenario import initial_states, stack_scenarios
    from uw_arm_sim.experiment.sweep.parameters import DEFAULT_RANGES
    from uw_arm_sim.experiment.sweep.spec import SweepSpec, scenario_for

    spec = SweepSpec.monte_carlo(DEFAULT_RANGES, samples=n, seed=seed)
    scenarios = [scenario_for(point, "adaptive_robust") for point in spec.points()]
    return stack_scenarios(scenarios), initial_states(scenarios)


def worker(n: int, steps: int, chunks: int) -> dict[str, float]:
    """Run `steps` closed-loop steps of n arms (as `chunks` equal calls per step), once the
    parent says go (a line on stdin) after every worker has said it is ready."""
    import dataclasses

    from uw_arm_sim.experiment import closed_loop
    from uw_arm_sim.model.config import RunParams

    sc, x0 = batch(n)
    sc = dataclasses.replace(sc, run=RunParams(steps=steps))
    if n == 1:  # one arm, unbatched: the single-arm path (float arithmetic), as a node runs it
        x0 = x0[0]
    if chunks > 1:
        from uw_arm_sim.experiment.sweep.run import split_batch
        parts = split_batch(sc, x0, chunks)
    else:
        parts = [(sc, x0)]
    loops = [closed_loop.steps(s, x) for s, x in parts]
    next(zip(*loops, strict=True))  # warm up: k = 0
    print("ready", flush=True)
    sys.stdin.readline()
    t0 = time.perf_counter()
    for _ in zip(*loops, strict=True):
        pass
    return {"seconds": time.perf_counter() - t0, "arm_steps": n * steps}


def run_config(n: int, steps: int, processes: int, chunks: int, env: dict[str, str]) -> float:
    """arm-steps/s of n arms split over `processes` processes (wall time of the slowest)."""
    procs = [subprocess.Popen(
        [sys.executable, __file__, "--worker", str(n // processes), str(steps), str(chunks)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env={**os.environ, **env})
        for _ in range(processes)]
    for p in procs:  # every process has imported, built its batch and taken step 0
        assert p.stdout is not None and p.stdout.readline() == "ready\n"
    for p in procs:
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    results = [json.loads(p.communicate()[0]) for p in procs]
    return sum(r["arm_steps"] for r in results) / max(r["seconds"] for r in results)


def breakdown(n: int, env_note: str) -> None:
    """Time the parts of one closed-loop step for n arms."""
    import timeit

    import numpy as np

    from uw_arm_controller import law
    from uw_arm_sim.experiment import closed_loop
    from uw_arm_sim.model import paper_arm

    sc, x0 = batch(n)
    rng = np.random.default_rng(1)
    x = x0 + rng.uniform(-0.5, 0.5, x0.shape)
    q, dq = x[:, :2], x[:, 2:]
    a_hat = np.broadcast_to(np.asarray(sc.controller.a_hat0), (n, 5)).copy()
    points = paper_arm.hydro_points(q, sc.arm)
    current, wave = closed_loop.fluid_at(points, 0.3, sc.ocean)
    tau, _ = law.step(a_hat, 0.3, q, dq, 1e-3, sc.controller)
    u = current + wave
    h = paper_arm.inertia(q, sc.arm)
    rhs = rng.normal(size=(n, 2, 1))
    number = max(3, 20000 // n)
    kernel = closed_loop._CompiledStep(sc, (n,))
    kernel(0.0, 1e-3, True, x, a_hat, current[:, 0])  # compiled or loaded now
    parts = {
        "paper_arm.step (4 derivatives)": lambda: paper_arm.step(x, tau, u, 1e-3, sc.arm),
        "  4 x np.linalg.solve (no more in it)": lambda: [np.linalg.solve(h, rhs)
                                                          for _ in range(4)],
        "law.step": lambda: law.step(a_hat, 0.3, q, dq, 1e-3, sc.controller),
        "hydro_points + ocean": lambda: closed_loop.fluid_at(
            paper_arm.hydro_points(q, sc.arm), 0.3, sc.ocean),
        "4 x np.cos on (N,)": lambda: [np.cos(q[:, 1]) for _ in range(4)],
        "whole step, compiled (all of it)": lambda: kernel(0.3, 1e-3, True, x, a_hat,
                                                           current[:, 0]),
    }
    total = None
    print(f"\nbreakdown of one closed-loop step, N = {n} in one call ({env_note}), "
          f"median of 7 x {number}:")
    for name, f in parts.items():
        t = statistics.median(timeit.repeat(f, number=number, repeat=7)) / number
        if name.startswith("paper_arm"):
            total = t
        share = f"  {100 * t / total:5.1f} % of paper_arm.step" if name.startswith("  ") else ""
        print(f"  {name:32s} {t * 1e3:8.3f} ms  {t * 1e9 / n:7.1f} ns/arm{share}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200, help="steps per run at N=10,000")
    parser.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    parser.add_argument("--breakdown", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        n, steps, chunks = args.worker
        print(json.dumps(worker(int(n), int(steps), int(chunks))))
        return 0
    if args.breakdown:
        breakdown(int(args.breakdown[0]), args.breakdown[1])
        return 0

    big = args.steps
    configs = {
        "N=1": (1, 3000, 1, 1, {}),
        "N=100": (100, 1000, 1, 1, {}),
        "N=10,000, 1 core": (10_000, big, 1, 1, {}),
        "N=10,000, 1 core, malloc kept": (10_000, big, 1, 1, MALLOC_ENV),
        "N=10,000, 2 cores (2 x 5,000)": (10_000, big, 2, 1, {}),
        "N=10,000, 2 cores (2 x 5,000), malloc kept": (10_000, big, 2, 1, MALLOC_ENV),
        "N=10,000, 2 cores (2 x 2 calls of 2,500)": (10_000, big, 2, 2, {}),
    }
    rates: dict[str, list[float]] = {name: [] for name in configs}
    for _ in range(args.repeats):
        for name, (n, steps, processes, chunks, env) in configs.items():
            rates[name].append(run_config(n, steps, processes, chunks, env))
    base = statistics.median(rates["N=1"])
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"closed-loop arm-steps/s, median and best of {args.repeats} (baseline: N=1, i.e. "
          f"N single-arm runs; {os.cpu_count()} cores; load average after: {load}):")
    print(f"  {'configuration':46s} {'median':>10s} {'vs N=1':>7s} {'best':>10s} "
          f"{'best/target':>11s}")
    for name, rs in rates.items():
        med, best = statistics.median(rs), max(rs)
        target = f"{best / TARGET:10.2f}x" if name.startswith("N=10,000, 2") else ""
        print(f"  {name:46s} {med:10.0f} {med / base:6.0f}x {best:10.0f} {target:>11s}")
        print(f"  {'':46s} (runs: {', '.join(f'{r:.3g}' for r in rs)})")
    for n, env, note in ((10_000, {}, "default malloc"), (5_000, {}, "default malloc"),
                         (10_000, MALLOC_ENV, "malloc kept")):
        subprocess.run([sys.executable, __file__, "--breakdown", str(n), note],
                       env={**os.environ, **env}, check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
