"""A sweep run: its points cut into batches, each stepped in one call per step, on a scheduler.

A sweep varies scenario parameters (:data:`PARAMETERS`: gains, the current, the
waves, the true added mass and drag against the controller's nominal model),
runs every point with each controller mode side by side, and tabulates per run
the RMS and largest Cartesian tracking error and the final estimates.

Runs of one mode are stacked into batches (``scenario.stack_scenarios``) that the
core steps in one call per step. A described arm's scenario (``arm_description``)
runs through ``arm_loop`` the same way, the runs of a batch that share the true arm
stepped together, and reports the arm's own estimates. The batches go to a
scheduler: ``local`` runs them one after the other in this process; ``dask`` hands them to
``dask.distributed`` (a LocalCluster of worker processes). A run's numbers depend
only on its batch, never on the scheduler, so both give the same table.

numpy in the core; dask appears only here, and is imported only when asked for.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uw_arm_controller import law, nlink
from uw_arm_sim.experiment import arm_loop, closed_loop
from uw_arm_sim.experiment.arm_scenario import ArmScenario, geometry, stack_arm_scenarios
from uw_arm_sim.experiment.scenario import Scenario, initial_states, stack_scenarios
from uw_arm_sim.experiment.sweep.spec import (
    SweepSpec,
    arm_scenario_for,
    base_scenario,
    check_points,
    estimate_names,
    scenario_for,
)
from uw_arm_sim.graph.progress import Progress
from uw_arm_sim.model import dynamics, linear_params, paper_arm

SCHEDULERS = ("local", "dask")


@dataclass(frozen=True)
class Batch:
    """Runs of one mode, stepped together: (run id, point) pairs on one base scenario."""

    mode: str
    runs: tuple[tuple[int, dict[str, float]], ...]
    base: Scenario | ArmScenario
    steps: int | None


def batches(spec: SweepSpec, base: Scenario | ArmScenario | None = None) -> list[Batch]:
    """The sweep cut into batches; run id = point index * len(modes) + mode index."""
    base = base_scenario(spec.scenario) if base is None else base
    paper_only = sorted(set(spec.modes) - set(law.MODES))
    if paper_only and not isinstance(base, ArmScenario):
        raise ValueError(f"mode {paper_only[0]!r} runs on a described arm's law only (the "
                         f"paper case's law has {', '.join(law.MODES)}); sweep an arm "
                         f"scenario, e.g. --scenario paper_arm")
    points = spec.points()
    out = []
    for m, mode in enumerate(spec.modes):
        runs = [(i * len(spec.modes) + m, point) for i, point in enumerate(points)]
        for start in range(0, len(runs), spec.batch_size):
            out.append(Batch(mode, tuple(runs[start:start + spec.batch_size]), base, spec.steps))
    return out


def error_metrics(steps: Iterable[Any], error: Callable[[Any], np.ndarray],
                  shape: tuple[int, ...], on_step: Callable[[float], None] | None = None,
                  total: int = 0) -> tuple[dict[str, np.ndarray], Any]:
    """RMS, max and final |error(step)| over the steps, per arm of ``shape`` (m), and the
    last step. ``on_step(k / total)`` every 100 steps, when given."""
    sum_sq, max_sq, sq = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    last = None
    for last in steps:
        if on_step is not None and total and last.k % 100 == 0:
            on_step(last.k / total)
        err = error(last)
        sq = np.sum(err * err, axis=-1)
        sum_sq += sq
        np.maximum(max_sq, sq, out=max_sq)
    assert last is not None
    return {"rms_error_m": np.sqrt(sum_sq / (last.k + 1)), "max_error_m": np.sqrt(max_sq),
            "final_error_m": np.sqrt(sq)}, last


def tracking_metrics(sc: Scenario, x0: np.ndarray,
                     on_step: Callable[[float], None] | None = None) -> dict[str, np.ndarray]:
    """Run the closed loop; per arm: RMS and max |end effector(q) - end effector(qd)| over
    steps k = 0..N (m), and the final state, estimates and true parameters."""
    def error(st: closed_loop.Step) -> np.ndarray:
        qd = law.desired_trajectory(st.t)[0]
        return paper_arm.end_effector(st.x[..., :2], sc.arm) - paper_arm.end_effector(qd, sc.arm)

    out, last = error_metrics(closed_loop.steps(sc, x0), error, x0.shape[:-1], on_step,
                              int(np.max(sc.run.steps)))
    return {**out, "a_hat": last.a_hat,
            "actual": paper_arm.actual_parameters(last.x[..., :2], sc.arm), "x": last.x}


def arm_tracking_metrics(sc: ArmScenario, x0: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`tracking_metrics` for copies of a described arm (arm_loop.steps)."""
    ctrl, model, n = sc.controller, sc.model, sc.description.dof
    assert ctrl is not None

    def error(st: arm_loop.ArmStep) -> np.ndarray:
        qd = nlink.desired_trajectory(st.t, ctrl)[0]
        return dynamics.end_effector(st.x[..., :n], model) - dynamics.end_effector(qd, model)

    out, last = error_metrics(arm_loop.steps(sc, x0), error, x0.shape[:-1])
    st = arm_loop.structure(sc)
    if sc.true_arms:  # each copy's true values, of its own arm
        actual = np.stack([linear_params.parameters(last.x[i, :n], m, st)
                           for i, m in enumerate(sc.true_models())])
    else:
        actual = linear_params.parameters(last.x[..., :n], model, st)
    return {**out, "a_hat": last.theta_hat, "actual": actual, "x": last.x}


def arm_batch_metrics(scenarios: Sequence[ArmScenario]) -> dict[str, np.ndarray]:
    """:func:`arm_tracking_metrics` of each scenario, those that share an arm's geometry
    stepped together (a sweep over the true arm's added mass or drag included: each
    copy steps its own true arm, ``dynamics.TrueArms``)."""
    groups: dict[Any, list[int]] = {}
    for i, sc in enumerate(scenarios):
        groups.setdefault(geometry(sc.description), []).append(i)
    out: dict[str, np.ndarray] = {}
    for index in groups.values():
        group = [scenarios[i] for i in index]
        x0 = np.stack([arm_loop.initial_state(sc) for sc in group])
        for key, value in arm_tracking_metrics(stack_arm_scenarios(group), x0).items():
            if key not in out:
                out[key] = np.empty((len(scenarios),) + value.shape[1:])
            out[key][index] = value
    return out


def run_batch(batch: Batch, on_step: Callable[[float], None] | None = None
              ) -> list[dict[str, Any]]:
    """The table rows of one batch (a pure function of the batch: any scheduler).

    A run that diverges (its state or estimates overflow to inf or NaN) is one row with
    ``finite`` False and ``diverged`` True; numpy's overflow warnings are not printed, a
    diverged run is counted instead. ``on_step(fraction)`` is told how far the batch is.
    """
    with np.errstate(all="ignore"):
        return _run_batch(batch, on_step)


def _run_batch(batch: Batch, on_step: Callable[[float], None] | None) -> list[dict[str, Any]]:
    if isinstance(batch.base, ArmScenario):
        base = batch.base
        m = arm_batch_metrics([arm_scenario_for(point, batch.mode, base, batch.steps)
                               for _, point in batch.runs])
    else:
        scenarios = [scenario_for(point, batch.mode, batch.base, batch.steps)
                     for _, point in batch.runs]
        m = tracking_metrics(stack_scenarios(scenarios), initial_states(scenarios), on_step)
    names = estimate_names(batch.base)
    rows = []
    for i, (run_id, point) in enumerate(batch.runs):
        row: dict[str, Any] = {"run": run_id, "mode": batch.mode, **point}
        for key in ("rms_error_m", "max_error_m", "final_error_m"):
            row[key] = float(m[key][i])
        row.update({f"a_hat_{n}": float(v) for n, v in zip(names, m["a_hat"][i], strict=True)})
        row.update({f"actual_{n}": float(v) for n, v in zip(names, m["actual"][i],
                                                               strict=True)})
        row["finite"] = bool(np.all(np.isfinite(m["x"][i])) and np.all(np.isfinite(m["a_hat"][i]))
                             and math.isfinite(row["rms_error_m"]))
        row["diverged"] = not row["finite"]
        rows.append(row)
    return rows


def split_batch(sc: Scenario, x0: np.ndarray, parts: int) -> list[tuple[Scenario, np.ndarray]]:
    """A stacked scenario and its states cut into `parts` consecutive sub-batches."""
    def take(params: Any, index: slice) -> Any:
        return dataclasses.replace(params, **{
            f.name: getattr(params, f.name)[index] for f in dataclasses.fields(params)
            if isinstance(getattr(params, f.name), np.ndarray)})

    bounds = np.linspace(0, x0.shape[0], parts + 1).astype(int)
    out = []
    for lo, hi in itertools.pairwise(bounds):
        index = slice(int(lo), int(hi))
        out.append((Scenario(ocean=take(sc.ocean, index), arm=take(sc.arm, index),
                             run=take(sc.run, index), controller=take(sc.controller, index)),
                    x0[index]))
    return out


def run_local(work: Sequence[Batch], on_done: Callable[[int], None],
              on_part: Callable[[float], None] | None = None) -> list[dict[str, Any]]:
    """The scheduler of this module: the batches one after the other, in this process;
    ``on_part(runs)`` is told the runs of the batch in hand done so far (fractional)."""
    rows = []
    for batch in work:
        rows.extend(run_batch(batch, _scaled(on_part, len(batch.runs))))
        on_done(len(batch.runs))
    return rows


def _scaled(on_part: Callable[[float], None] | None, runs: int
            ) -> Callable[[float], None] | None:
    """on_part told runs done, from a batch's fraction done."""
    if on_part is None:
        return None
    return lambda fraction: on_part(fraction * runs)


def run_dask(work: Sequence[Batch], on_done: Callable[[int], None], workers: int = 2,
             address: str | None = None) -> list[dict[str, Any]]:
    """The batches handed to dask.distributed: a LocalCluster of `workers` processes,
    or the scheduler at `address`."""
    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    if address is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
    else:
        cluster = None
    try:
        with Client(cluster if cluster is not None else address) as client:
            futures = {client.submit(run_batch, batch, pure=False): batch for batch in work}
            rows = []
            for future in as_completed(futures):
                rows.extend(future.result())
                on_done(len(futures[future].runs))
            return rows
    finally:
        if cluster is not None:
            cluster.close()


def run_sweep(spec: SweepSpec, scheduler: str = "local", workers: int = 2,
              address: str | None = None, progress: Progress | None = None,
              base: Scenario | ArmScenario | None = None) -> list[dict[str, Any]]:
    """Every run of the sweep, ordered by run id."""
    if scheduler not in SCHEDULERS:
        raise ValueError(f"scheduler must be one of {SCHEDULERS}, got {scheduler!r}")
    check_points(spec, base)
    work = batches(spec, base)
    on_done = progress.update if progress is not None else (lambda n: None)
    if scheduler == "dask":
        rows = run_dask(work, on_done, workers, address)
    else:
        rows = run_local(work, on_done, progress.partial if progress is not None else None)
    if progress is not None:
        progress.close()
    return sorted(rows, key=lambda row: row["run"])
