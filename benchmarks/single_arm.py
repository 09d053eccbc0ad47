"""Benchmark: the per-call cost of the core for ONE arm (what each node pays per step).

paper_arm.step (one RK4 step), law.step (one control step), paper_arm.hydro_points, the
ocean at two points and a whole closed-loop step of the paper case (closed_loop.simulate
/ 3,001), in microseconds per call, for this tree and for a baseline
revision of the same modules (default: fa0ec23, the core before the batched
rewrite), each timed in its own process on the same inputs, in alternation,
REPEATS times; the medians and ratios are printed. The two trees are first checked
to agree on the paper case (3,001 steps) to 1e-12.

    .venv/bin/python benchmarks/single_arm.py [--baseline REV] [--repeats 5]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("uw_ocean_env", "uw_arm_sim", "uw_arm_controller")

TIMING = r"""
import json, sys, timeit
import numpy as np
from uw_arm_sim.experiment import closed_loop
from uw_arm_sim.model import paper_arm
from uw_arm_controller import law
from uw_ocean_env import ocean
from uw_arm_sim.experiment.scenario import Scenario
sc = Scenario()
arm, p, sea = sc.arm, sc.controller, sc.ocean
x = np.array([0.1, 0.2, 0.3, 0.4]); tau = np.array([1.0, 2.0]); u = np.full((2, 3), 0.1)
a = np.array(p.a_hat0); pts = paper_arm.hydro_points(x[:2], arm)
calls = {
    "paper_arm.step": lambda: paper_arm.step(x, tau, u, 1e-3, arm),
    "law.step": lambda: law.step(a, 0.5, x[:2], x[2:], 1e-3, p),
    "paper_arm.hydro_points": lambda: paper_arm.hydro_points(x[:2], arm),
    "ocean (current + wave)": lambda: (ocean.current_velocity(pts, 0.5, sea),
                                       ocean.wave_velocity(pts, 0.5, sea)),
}
out = {name: min(timeit.repeat(f, number=400, repeat=5)) / 400 * 1e6
       for name, f in calls.items()}
# the whole closed-loop step as closed_loop.simulate runs the paper case (records every step)
out["closed-loop step (simulate)"] = min(timeit.repeat(
    lambda: closed_loop.simulate(sc), number=1, repeat=2)) / 3001 * 1e6
if sys.argv[1:] == ["--dump"]:
    r = closed_loop.simulate(sc)
    out = {"q": r["q"].tolist(), "a_hat": r["a_hat"].tolist()}
print(json.dumps(out))
"""


def tree_of(rev: str, into: Path) -> Path:
    """The three packages of revision `rev` extracted under `into`."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, *PACKAGES],
                             check=True, capture_output=True).stdout
    path = into / rev
    path.mkdir()
    with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
        tar.extractall(path, filter="data")
    return path


def measure(tree: Path, *extra: str) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", TIMING, *extra], env=env, cwd=tree,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="fa0ec23", help="git revision (%(default)s)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        trees = {f"baseline {args.baseline}": tree_of(args.baseline, Path(tmp)),
                 "this tree": ROOT}
        dumps = [measure(t, "--dump") for t in trees.values()]
        diff = max(float(np.max(np.abs(np.array(dumps[0][k]) - np.array(dumps[1][k]))))
                   for k in ("q", "a_hat"))
        print(f"paper case, 3,001 steps: max |difference| of q, a^ between the trees = "
              f"{diff:.1e}")
        if not diff < 1e-12:
            print("the trees disagree: not timing", file=sys.stderr)
            return 1
        runs: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(args.repeats):
            for name, tree in trees.items():
                runs[name].append(measure(tree))
    base_name, new_name = trees
    print(f"one arm, microseconds per call (best of 5 x 400 per process, median of "
          f"{args.repeats} processes):")
    print(f"  {'call':24s} {base_name:>18s} {new_name:>12s} {'speed-up':>9s}")
    for call in runs[base_name][0]:
        before = statistics.median(r[call] for r in runs[base_name])
        after = statistics.median(r[call] for r in runs[new_name])
        print(f"  {call:24s} {before:18.1f} {after:12.1f} {before / after:8.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
