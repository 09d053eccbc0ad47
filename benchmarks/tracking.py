"""Benchmark: how each mode of the n-link law tracks on the default gains, and what its
estimates learn, on the shipped arms and the random arms of uw_arm_sim.model.random_arms.

Every gain derived (the scenario's own gains left out, nlink.default_gains), the four
modes side by side from rest (uw_arm_sim.experiment.tracking.track), at each end time:
RMS / max end-effector error (mm) per mode, adaptive_robust over baseline (AR/B) and
over true_model (AR/T), and the prediction error of adaptive_robust's estimates
(|Y theta^ - Y theta| over the last period before the end, over the nominal model's),
and how large its estimates grew (max |theta^_j| over max |theta_j|). Prints the table
in markdown (docs/tracking.md holds today's), then the random arms' medians and worst.

    .venv/bin/python benchmarks/tracking.py [--ends 3,30] [--arms 40 | --seeds 0,6,13]
                                            [--jobs 1] [--shipped four_link,alpha5,...]
                                            [--check]

--check ends with status 1 and names the arms that miss a target of issue 23: no mode
diverged; adaptive_robust within TRUE_MODEL_BOUND of true_model and at most 1 of the
baseline at the first end time; its prediction error at most PREDICTION_BOUND and its
estimates within ESTIMATE_BOUND of the true parameters' size at the last.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uw_arm_controller import nlink  # noqa: E402
from uw_arm_sim.experiment.arm_scenario import ArmScenario, load_arm_scenario  # noqa: E402
from uw_arm_sim.experiment.scenario import scenario_path  # noqa: E402
from uw_arm_sim.experiment.tracking import Tracking, track  # noqa: E402
from uw_arm_sim.model.config import RunParams  # noqa: E402
from uw_arm_sim.model.random_arms import ARMS, random_arm  # noqa: E402
from uw_arm_sim.model.sea import OceanParams  # noqa: E402
from uw_arm_sim.plant.supervision import SupervisionParams  # noqa: E402

SHIPPED = ("four_link", "alpha5", "three_link", "vertical_two_link", "paper_arm")
TRUE_MODEL_BOUND = 2.0  #: issue 23.1: AR RMS over true_model's
PREDICTION_BOUND = 0.5  #: issue 23.2: the prediction error over the nominal model's
ESTIMATE_BOUND = 10.0  #: bounded estimates: max |theta^_j| over max |theta_j|


def misses(r: Tracking) -> list[str]:
    """The targets of issue 23 that adaptive_robust misses on one arm (--check)."""
    ar, b, t = (r.modes.index(m) for m in ("adaptive_robust", "baseline", "true_model"))
    out = [f"{m} diverged at step {d}" for m, d in zip(r.modes, r.diverged, strict=True)
           if d is not None]
    if not r.rms[0, ar] <= TRUE_MODEL_BOUND * r.rms[0, t]:
        out.append(f"AR/T {r.rms[0, ar] / r.rms[0, t]:.2f} at {r.ends[0]:g} s")
    if not r.rms[0, ar] <= r.rms[0, b]:
        out.append(f"AR/B {r.rms[0, ar] / r.rms[0, b]:.3f} at {r.ends[0]:g} s")
    if not r.prediction[-1, ar] <= PREDICTION_BOUND:
        out.append(f"prediction error {r.prediction[-1, ar]:.3f} at {r.ends[-1]:g} s")
    if not r.estimate_size[ar] <= ESTIMATE_BOUND:
        out.append(f"estimate size {r.estimate_size[ar]:.3g}")
    return out


def scenario(name: str) -> ArmScenario:
    """A shipped arm scenario on the default gains, or random arm ``random<seed>``."""
    if name.startswith("random"):
        desc = random_arm(int(name.removeprefix("random")))
        zeros = (0.0,) * desc.dof
        return ArmScenario(desc, OceanParams(), RunParams(initial_q=zeros, initial_dq=zeros),
                           nlink.nlink_controller({}, desc, OceanParams()))
    return load_arm_scenario(scenario_path(name), derive_gains=True)


def run(name: str, ends: tuple[float, ...]) -> tuple[str, int, Tracking, float]:
    start = time.perf_counter()
    sc = scenario(name)
    label = sc.description.name if name.startswith("random") else name
    return (label, sc.description.dof, track(sc, ends, SupervisionParams().max_joint_speed),
            time.perf_counter() - start)


def rows(label: str, n: int, r: Tracking) -> list[str]:
    out = []
    for i, end in enumerate(r.ends):
        cells = [f"{1e3 * r.rms[i, m]:.3g} / {1e3 * r.max[i, m]:.3g}"
                 if np.isfinite(r.rms[i, m]) else f"diverged at step {r.diverged[m]}"
                 for m in range(len(r.modes))]
        ar, b, t = (r.rms[i, r.modes.index(m)] for m in ("adaptive_robust", "baseline",
                                                          "true_model"))
        pe = r.prediction[i, r.modes.index("adaptive_robust")]
        size = r.estimate_size[r.modes.index("adaptive_robust")]
        out.append(f"| {label} | {n} | {end:g} | " + " | ".join(cells)
                   + f" | {ar / b:.3f} | {ar / t:.2f} | {pe:.3f} | {size:.3g} |")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ends", default="3,30", help="end times (s), comma-separated")
    parser.add_argument("--arms", type=int, default=ARMS, help="random arms, seeds 0..N-1")
    parser.add_argument("--seeds", help="the random arms' seeds instead, comma-separated")
    parser.add_argument("--shipped", default=",".join(SHIPPED),
                        help="shipped arm scenarios, comma-separated ('' for none)")
    parser.add_argument("--jobs", type=int, default=1, help="processes in parallel")
    parser.add_argument("--check", action="store_true",
                        help="status 1 if an arm misses a target of issue 23 (named)")
    args = parser.parse_args()
    ends = tuple(float(v) for v in args.ends.split(","))
    seeds = [int(v) for v in args.seeds.split(",")] if args.seeds else range(args.arms)
    names = [v for v in args.shipped.split(",") if v] + [f"random{i}" for i in seeds]
    start = time.perf_counter()
    header = ("| arm | n | T (s) | " + " | ".join(f"{m} RMS / max (mm)" for m in nlink.MODES)
              + " | AR/B | AR/T | prediction error | estimate size |")
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    results = []
    with concurrent.futures.ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for label, n, r, seconds in pool.map(run, names, [ends] * len(names)):
            print("\n".join(rows(label, n, r)), flush=True)
            print(f"[tracking] {label}: {seconds:.0f} s", file=sys.stderr, flush=True)
            results.append((label, r))
    randoms = [r for label, r in results if label.startswith("random")]
    for i, end in enumerate(ends):
        if not randoms:
            break
        ar = np.array([r.rms[i, r.modes.index("adaptive_robust")] for r in randoms])
        b = np.array([r.rms[i, r.modes.index("baseline")] for r in randoms])
        t = np.array([r.rms[i, r.modes.index("true_model")] for r in randoms])
        pe = np.array([r.prediction[i, r.modes.index("adaptive_robust")] for r in randoms])
        bad = sum(any(d is not None for d in r.diverged) for r in randoms)
        print(f"\n{len(randoms)} random arms, T = {end:g} s: AR/B median {np.median(ar / b):.3f}"
              f" (max {np.max(ar / b):.3f}, above 1: {int(np.sum(ar / b > 1.0))}); AR/T "
              f"median {np.median(ar / t):.2f} (max {np.max(ar / t):.2f}, above 2: "
              f"{int(np.sum(ar / t > 2.0))}); prediction error median {np.median(pe):.3f} "
              f"(max {np.max(pe):.3f}); runs with a diverged mode: {bad}")
    print(f"\n{len(names)} arms in {time.perf_counter() - start:.0f} s")
    if not args.check:
        return 0
    missed = [(label, m) for label, r in results if (m := misses(r))]
    for label, m in missed:
        print(f"{label}: misses {'; '.join(m)}")
    print(f"issue 23's targets: {len(results) - len(missed)} of {len(results)} arms meet all")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
