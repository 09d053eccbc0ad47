"""Benchmark: the n-link core per call, for each shipped arm, beside the paper case's own core.

For each arm of config/arms/: one RK4 step of uw_arm_sim.model.dynamics (one arm, and a batch
of N states in one call), one step of the n-link law (uw_arm_controller.nlink), and the
hydro points, in microseconds per call (median of REPEATS timings). Two baselines in the
same run: the numpy references of the compiled step and law (dynamics.reference_step,
nlink.reference_control; the ratio is the speed-up) and the paper case's plant.step and
law.step (uw_arm_sim.model.paper_arm, uw_arm_controller.law) on the same state. First,
the kernels' start-up: numba's import and loading the compiled kernels from its cache
(a fresh process). Then the whole closed loop as ``uwarm sweep`` runs it, B runs at once.

    .venv/bin/python benchmarks/nlink.py [--repeats 5] [--batch 1,100,1000]
                                         [--loop-batch 1,16,256] [--loop-steps 200]
"""
from __future__ import annotations

import argparse
import functools
import statistics
import subprocess
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uw_arm_controller import law, nlink  # noqa: E402
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario  # noqa: E402
from uw_arm_sim.experiment.scenario import scenario_path  # noqa: E402
from uw_arm_sim.model import (  # noqa: E402
    arm,
    dynamics,
    linear_params,  # noqa: E402
)
from uw_arm_sim.model import paper_arm as plant  # noqa: E402

SCENARIOS = ("paper_arm", "vertical_two_link", "three_link")


def per_call_us(fn, repeats: int) -> float:
    """Median microseconds per call of fn over ``repeats`` timings."""
    number = max(1, int(0.2 / max(timeit.timeit(fn, number=1), 1e-6)))
    return statistics.median(timeit.timeit(fn, number=number) / number * 1e6
                             for _ in range(repeats))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch", default="1,100,1000", help="batch sizes N, comma-separated")
    parser.add_argument("--loop-batch", default="1,16,256",
                        help="closed-loop batch sizes B, comma-separated")
    parser.add_argument("--loop-steps", type=int, default=200)
    args = parser.parse_args()
    sizes = [int(v) for v in args.batch.split(",")]
    args.loop_batch = [int(v) for v in args.loop_batch.split(",")]
    rng = np.random.default_rng(0)

    x2, tau2, u2 = np.array([0.3, 0.4, 0.1, -0.2]), np.array([1.0, 0.5]), np.zeros((2, 3))
    a_hat = np.array(law.nominal_estimates(plant.PAPER_ARM), dtype=np.float64)
    paper_step = per_call_us(lambda: plant.step(x2, tau2, u2, 1e-3, plant.PAPER_ARM),
                             args.repeats)
    paper_law = per_call_us(lambda: law.step(a_hat, 0.5, x2[:2], x2[2:], 1e-3,
                                             law.ControllerParams()), args.repeats)
    print(f"baseline, the paper case's own core: plant.step {paper_step:8.1f} us, "
          f"law.step {paper_law:8.1f} us")
    startup = subprocess.run(
        [sys.executable, "-c", "import time; t = time.perf_counter(); "
         "from uw_arm_sim.model import warm_up; i = time.perf_counter() - t; "
         "print(i, warm_up.every_kernel())"], capture_output=True, text=True, check=True,
        cwd=Path(__file__).resolve().parent.parent).stdout.split()
    print(f"kernels' start-up in a fresh process: import {float(startup[0]):.2f} s, "
          f"load (or compile) {float(startup[1]):.2f} s")
    print()
    header = (f"{'arm':18s} {'n':>2s} {'P':>3s} {'step us':>9s} {'ref us':>9s} {'x':>5s} "
              f"{'law us':>9s} {'ref us':>9s} {'x':>5s} {'points us':>9s}")
    header += "".join(f" {'N=' + str(n) + ' st/s':>13s}" for n in sizes)
    print(header)
    for name in SCENARIOS:
        sc = load_arm_scenario(scenario_path(name))
        model, ctrl = sc.model, sc.controller
        assert ctrl is not None
        st = linear_params.structure(model)
        n = model.dof
        x = np.concatenate((rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)))
        tau, u = rng.uniform(-1, 1, n), np.zeros((model.n_points, 3))
        theta = linear_params.parameters(x[:n], model, st, dry=True)
        call = functools.partial
        step_us = per_call_us(call(dynamics.step, x, tau, u, 1e-3, model), args.repeats)
        ref_us = per_call_us(call(dynamics.reference_step, x, tau, u, 1e-3, model),
                             args.repeats)
        law_us = per_call_us(call(nlink.step, theta, 0.5, x[:n], x[n:], 1e-3, model, st, ctrl),
                             args.repeats)
        ref_law_us = per_call_us(call(nlink.reference_control, 0.5, x[:n], x[n:], theta, model,
                                      st, ctrl), args.repeats)
        points_us = per_call_us(call(dynamics.hydro_points, x[:n], model), args.repeats)
        row = (f"{name:18s} {n:2d} {model.n_points:3d} {step_us:9.1f} {ref_us:9.1f} "
               f"{ref_us / step_us:5.0f} {law_us:9.1f} {ref_law_us:9.1f} "
               f"{ref_law_us / law_us:5.0f} {points_us:9.1f}")
        for size in sizes:
            xb = np.broadcast_to(x, (size, 2 * n)).copy()
            tb = np.broadcast_to(tau, (size, n)).copy()
            ub = np.zeros((size, model.n_points, 3))
            us = per_call_us(call(dynamics.step, xb, tb, ub, 1e-3, model), args.repeats)
            row += f" {size / us * 1e6:13,.0f}"
        print(row)
    # the paper's arm as a description against plant.py, the same state: the same physics
    model = arm.model_from_description(arm.paper_description())
    gap = np.max(np.abs(dynamics.step(x2, tau2, u2, 1e-3, model)
                        - plant.step(x2, tau2, u2, 1e-3, plant.PAPER_ARM)))
    print(f"\npaper arm: dynamics.step - plant.step = {gap:.1e} (same state and torque)")
    print("st/s: arm-steps per second of dynamics.step on a batch of N states in one call;")
    print("ref: the numpy reference of the compiled step / law; x: reference / compiled")
    print()
    closed_loop_rates(args.loop_batch, args.loop_steps)
    return 0


def closed_loop_rates(sizes: list[int], steps: int) -> None:
    """The whole closed loop (arm_loop.steps: the fluid, the law, RK4) as a sweep runs
    it: B runs of each arm, differing in K, stepped together."""
    from uw_arm_sim.experiment import arm_loop
    from uw_arm_sim.experiment.arm_scenario import stack_arm_scenarios
    from uw_arm_sim.experiment.sweep.spec import arm_scenario_for

    print(f"closed loop, {steps} steps (uwarm sweep's path), arm-steps/s:")
    print(f"{'arm':18s}" + "".join(f" {'B=' + str(b):>10s}" for b in sizes))
    for name in SCENARIOS:
        base = load_arm_scenario(scenario_path(name))
        row = f"{name:18s}"
        for size in sizes:
            runs = [arm_scenario_for({"K": 5.0 + i / size}, "adaptive_robust", base, steps)
                    for i in range(size)]
            x0 = np.stack([arm_loop.initial_state(sc) for sc in runs])
            sc = stack_arm_scenarios(runs)
            start = timeit.default_timer()
            for _ in arm_loop.steps(sc, x0):
                pass
            elapsed = timeit.default_timer() - start
            row += f" {size * (steps + 1) / elapsed:10,.0f}"
        print(row)


if __name__ == "__main__":
    sys.exit(main())
