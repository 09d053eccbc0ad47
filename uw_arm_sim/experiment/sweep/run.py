"""Parameter sweeps of the closed loop: a grid or a seeded Monte Carlo, run in batches.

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

A spec is flags or a small YAML file (flags win), e.g.::

    # uwarm sweep --spec sweep.yaml --out sweep/   (add --dask for dask.distributed)
    grid:
      K: [5, 10, 20]
    ranges:                      # Monte Carlo: uniform in [low, high]
      current_speed: [0.0, 1.0]
      drag_scale: [0.5, 2.0]
    samples: 16                  # draws per grid point
    seed: 0
    modes: [adaptive_robust, baseline]   # or adaptive; true_model on a described arm
    steps: 3000

or ``uwarm sweep --grid K=5,10,20 --range current_speed=0:1 --samples 16``. The
output directory gets ``sweep.csv`` (one row per run) and ``rms_vs_<name>.png``.
"""
from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import yaml

from uw_arm_controller import law, nlink
from uw_arm_sim.experiment import arm_loop, closed_loop
from uw_arm_sim.experiment.arm_scenario import (
    ArmScenario,
    arm_name_of,
    geometry,
    load_arm_scenario,
    stack_arm_scenarios,
)
from uw_arm_sim.experiment.scenario import (
    Scenario,
    initial_states,
    load_scenario,
    scenario_path,
    stack_scenarios,
)
from uw_arm_sim.experiment.sweep_parameters import DEFAULT_RANGES, PARAMETERS  # noqa: F401
from uw_arm_sim.model import dynamics, linear_params, paper_arm
from uw_arm_sim.model.arm_files import speed_bound
from uw_arm_sim.model.text import plain
from uw_ocean_env import ocean

ESTIMATES = ("a1", "a2", "a3", "b1", "b2")
SCHEDULERS = ("local", "dask")


def _check_names(names: Iterable[str]) -> None:
    unknown = sorted(set(names) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"unknown sweep parameters {unknown}; known: {', '.join(PARAMETERS)}")


def scenario_for(point: Mapping[str, float], mode: str, base: Scenario | None = None,
                 steps: int | None = None) -> Scenario:
    """The base scenario (default: the paper case) with the point's parameters set.

    The controller keeps its nominal estimates a^(0) (the mismatch is the point of a
    sweep) and its V_f = |u_c| + u_wa follows the swept sea (MODEL.md 5).
    """
    _check_names(point)
    base = Scenario() if base is None else base
    sea, arm, ctrl = sea_for(point, base.ocean), base.arm, base.controller
    if "added_mass_scale" in point:
        f = point["added_mass_scale"]
        arm = dataclasses.replace(arm, m_ad1=arm.m_ad1 * f, m_ad2=arm.m_ad2 * f,
                                  I_ad1=arm.I_ad1 * f, I_ad2=arm.I_ad2 * f)
    if "drag_scale" in point:
        f = point["drag_scale"]
        arm = dataclasses.replace(arm, b1=arm.b1 * f, b2=arm.b2 * f)
    gains: dict[str, Any] = {}
    if "K" in point:
        gains["K"] = (float(point["K"]),) * 2
    if "K_D" in point:
        gains["K_D"] = (float(point["K_D"]),) * 2
    if "Gamma_scale" in point:
        gains["Gamma"] = tuple(float(g) * point["Gamma_scale"] for g in np.asarray(ctrl.Gamma))
    v_f = float(ocean.fluid_speed_bound(sea, np.asarray(arm.base)[..., 2]))
    ctrl = dataclasses.replace(ctrl, mode=mode, fluid_speed_bound=v_f, **gains)
    run = base.run if steps is None else dataclasses.replace(base.run, steps=steps)
    return Scenario(ocean=sea, arm=arm, run=run, controller=ctrl)


def check_points(spec: SweepSpec, base: Scenario | ArmScenario | None = None) -> None:
    """ValueError for the first point whose sea the ocean node would refuse (a breaking
    wave), with the ocean's own reason and the point as the user gave it."""
    sea = (base_scenario(spec.scenario) if base is None else base).ocean
    for i, point in enumerate(spec.points()):
        try:
            ocean.check_unbroken(sea_for(point, sea))
        except ValueError as err:
            where = ", ".join(f"{name}={plain(value)}" for name, value in point.items())
            raise ValueError(f"sweep point {i} ({where}): {err}; the ocean node refuses "
                             "such a sea") from None


def sea_for(point: Mapping[str, float], sea: ocean.OceanParams) -> ocean.OceanParams:
    """The base sea with the point's waves and current (speed and direction) set."""
    changes: dict[str, Any] = {name: float(point[name])
                               for name in ("wave_amplitude", "wave_length") if name in point}
    if "current_speed" in point or "current_direction" in point:
        cx, cy, cz = (float(c) for c in np.asarray(sea.current))
        speed = point.get("current_speed", math.hypot(cx, cy))
        direction = point.get("current_direction", math.atan2(cy, cx))
        changes["current"] = (speed * math.cos(direction), speed * math.sin(direction), cz)
    return dataclasses.replace(sea, **changes)


def arm_scenario_for(point: Mapping[str, float], mode: str, base: ArmScenario,
                     steps: int | None = None) -> ArmScenario:
    """A described arm's scenario with the point's parameters set, as :func:`scenario_for`.

    K and K_D set every joint's gain (K_D the constant diagonal of K_D(q), beside
    damping_rate's lambda H0(q)); Gamma_scale multiplies gamma_inertial,
    gamma_drag and gamma_friction; added_mass_scale and drag_scale multiply every
    link's true added mass and inertia, and drag b. The law's regressor and its start
    theta^(0) (the dry arm) depend on the geometry alone, so the controller keeps
    its nominal model while the true arm changes.
    """
    _check_names(point)
    assert base.controller is not None
    sea = sea_for(point, base.ocean)
    links = base.description.links
    if "added_mass_scale" in point:
        f = float(point["added_mass_scale"])
        def scaled(v: tuple[float, float, float]) -> tuple[float, float, float]:
            return (f * v[0], f * v[1], f * v[2])

        links = tuple(dataclasses.replace(link, added_mass=scaled(link.added_mass),
                                          added_inertia=scaled(link.added_inertia))
                      for link in links)
    if "drag_scale" in point:
        f = float(point["drag_scale"])
        links = tuple(dataclasses.replace(link, drag=f * link.drag) for link in links)
    desc = dataclasses.replace(base.description, links=links)
    ctrl = base.controller
    n = desc.dof
    gains: dict[str, Any] = {name: (float(point[name]),) * n
                             for name in ("K", "K_D") if name in point}
    if "Gamma_scale" in point:
        gains.update({name: getattr(ctrl, name) * float(point["Gamma_scale"])
                      for name in ("gamma_inertial", "gamma_drag", "gamma_friction")})
    ctrl = dataclasses.replace(ctrl, mode=mode, fluid_speed_bound=speed_bound(desc, sea),
                               **gains)
    run = base.run if steps is None else dataclasses.replace(base.run, steps=steps)
    return dataclasses.replace(base, description=desc, ocean=sea, run=run, controller=ctrl)


@dataclass(frozen=True)
class SweepSpec:
    """What to run: grid values and/or Monte Carlo ranges, the modes, the run length."""

    grid: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    samples: int = 1  #: Monte Carlo draws (for each grid point)
    seed: int = 0
    modes: tuple[str, ...] = ("adaptive_robust", "baseline")
    steps: int | None = None  #: None: the scenario's
    scenario: str = "paper_case"  #: shipped name or YAML path of the base scenario
    batch_size: int = 256  #: runs stepped in one call

    def __post_init__(self) -> None:
        _check_names(self.grid)
        _check_names(self.ranges)
        both = sorted(set(self.grid) & set(self.ranges))
        if both:
            raise ValueError(f"{both}: a parameter is either on the grid or drawn, not both")
        if not self.grid and not self.ranges:
            raise ValueError("nothing to sweep: give grid values or Monte Carlo ranges")
        for name, values in self.grid.items():
            if len(values) == 0:
                raise ValueError(f"grid {name}: no values")
        for name, (low, high) in self.ranges.items():
            if not low <= high:
                raise ValueError(f"range {name}: low {low} > high {high}")
        for mode in self.modes:
            if mode not in nlink.MODES:
                raise ValueError(f"mode {mode!r}: not one of {nlink.MODES}")
        if not self.modes:
            raise ValueError("no controller modes")
        if self.samples < 1 or self.batch_size < 1:
            raise ValueError("samples and batch_size must be >= 1")
        if self.steps is not None and self.steps < 0:
            raise ValueError("steps must be >= 0")

    @classmethod
    def monte_carlo(cls, ranges: Mapping[str, tuple[float, float]], samples: int,
                    seed: int = 0, **kwargs: Any) -> SweepSpec:
        return cls(ranges=dict(ranges), samples=samples, seed=seed, **kwargs)

    @property
    def names(self) -> list[str]:
        """The swept parameters, in :data:`PARAMETERS` order."""
        return [n for n in PARAMETERS if n in self.grid or n in self.ranges]

    def points(self) -> list[dict[str, float]]:
        """Every grid point times `samples` seeded draws of the ranges, in a fixed order."""
        grid_names = [n for n in PARAMETERS if n in self.grid]
        drawn = [n for n in PARAMETERS if n in self.ranges]
        combos = list(itertools.product(*(self.grid[n] for n in grid_names)))
        rng = np.random.default_rng(self.seed)
        lows = np.array([self.ranges[n][0] for n in drawn], dtype=np.float64)
        highs = np.array([self.ranges[n][1] for n in drawn], dtype=np.float64)
        draws = lows + (highs - lows) * rng.random((len(combos), self.samples, len(drawn)))
        points = []
        for combo, combo_draws in zip(combos, draws, strict=True):
            for draw in combo_draws if drawn else combo_draws[:1]:
                point = {n: float(v) for n, v in zip(grid_names, combo, strict=True)}
                point.update({n: float(v) for n, v in zip(drawn, draw, strict=True)})
                points.append(point)
        return points


def load_spec(path: Path | str, **overrides: Any) -> SweepSpec:
    """A spec from a small YAML file (keys of :class:`SweepSpec`), with overrides."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping")
    unknown = sorted(set(data) - {f.name for f in dataclasses.fields(SweepSpec)})
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown}")
    return spec_from_mapping({**data, **{k: v for k, v in overrides.items() if v is not None}})


def spec_from_mapping(data: Mapping[str, Any]) -> SweepSpec:
    kwargs = dict(data)
    if "grid" in kwargs:
        kwargs["grid"] = {str(k): tuple(float(v) for v in vs) for k, vs in kwargs["grid"].items()}
    if "ranges" in kwargs:
        kwargs["ranges"] = {str(k): (float(lo), float(hi))
                            for k, (lo, hi) in kwargs["ranges"].items()}
    if "modes" in kwargs:
        kwargs["modes"] = tuple(kwargs["modes"])
    return SweepSpec(**kwargs)


# -- batches ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Batch:
    """Runs of one mode, stepped together: (run id, point) pairs on one base scenario."""

    mode: str
    runs: tuple[tuple[int, dict[str, float]], ...]
    base: Scenario | ArmScenario
    steps: int | None


def base_scenario(name_or_path: str) -> Scenario | ArmScenario:
    """The sweep's base: the paper case's scenario, or a described arm's."""
    path = scenario_path(name_or_path)
    return load_arm_scenario(path) if arm_name_of(path) else load_scenario(path)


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


def estimate_names(base: Scenario | ArmScenario) -> tuple[str, ...]:
    """The estimated parameters a row reports: a1..b2, or the described arm's."""
    return arm_loop.structure(base).names if isinstance(base, ArmScenario) else ESTIMATES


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


# -- schedulers --------------------------------------------------------------------------


class Progress:
    """One status line, rewritten in place, on a terminal (as the runs of a batch step,
    too); elsewhere (a log, a pipe) one line every ``period`` s of a sweep that lasts
    longer than that, so a long sweep shows progress and a short one prints nothing."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None,
                 enabled: bool | None = None, period: float = 10.0,
                 clock: Callable[[], float] = time.monotonic, unit: str = "runs") -> None:
        self.total, self.label, self.done, self.unit = total, label, 0, unit
        self.part = 0.0  # runs of the batch in hand done so far
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.period, self.clock = period, clock
        self.start = self.last_line = clock()
        self.last_drawn = -math.inf
        self._draw()

    def update(self, n: int = 1) -> None:
        self.done += n
        self.part = 0.0
        self._draw()

    def partial(self, runs: float) -> None:
        """The batch in hand has done ``runs`` of its runs' steps' worth."""
        self.part = runs
        now = self.clock()
        if now - self.last_drawn >= 0.2:  # a terminal redraw at most 5 times a second
            self._draw()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    def _text(self) -> str:
        done = self.done + self.part
        elapsed = self.clock() - self.start
        left = elapsed / done * (self.total - done) if done else math.nan
        eta = f", ~{left:.0f} s left" if done and done < self.total else ""
        return f"{done:.0f}/{self.total} {self.unit}, {elapsed:.1f} s{eta}"

    def _draw(self) -> None:
        now = self.clock()
        self.last_drawn = now
        if not self.enabled:
            if now - self.last_line >= self.period:
                self.last_line = now
                self.stream.write(f"{self.label}: {self._text()}\n")
                self.stream.flush()
            return
        width = 30
        filled = int(width * (self.done + self.part) // max(self.total, 1))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{self._text()}\x1b[K")
        self.stream.flush()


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


# -- outputs -----------------------------------------------------------------------------


def columns(spec: SweepSpec, estimates: Sequence[str] = ESTIMATES) -> list[str]:
    return (["run", "mode", *spec.names, "rms_error_m", "max_error_m", "final_error_m"]
            + [f"a_hat_{n}" for n in estimates] + [f"actual_{n}" for n in estimates]
            + ["finite", "diverged"])


def write_csv(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, path: Path,
              estimates: Sequence[str] = ESTIMATES) -> Path:
    """The table; floats in repr, so that the file round-trips exactly."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        names = columns(spec, estimates)
        writer.writerow(names)
        for row in rows:
            writer.writerow([repr(row[n]) if isinstance(row[n], float) else row[n]
                             for n in names])
    return path


def plot(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, out: Path) -> list[Path]:
    """RMS tracking error against each swept parameter, per mode, with its spread (PNG).

    Grid parameters: the median over the other parameters at each value, the band
    from min to max. Drawn parameters: every run as a dot, the median and the 25-75 %
    band over ten bins.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    colors = dict(zip(nlink.MODES, ("tab:blue", "tab:green", "tab:red", "tab:gray"),
                      strict=True))
    for name in spec.names:
        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
        for mode in spec.modes:
            sel = [r for r in rows if r["mode"] == mode and r["finite"]]
            if not sel:
                continue
            x = np.array([r[name] for r in sel])
            y = np.array([r["rms_error_m"] for r in sel]) * 1e3
            color = colors[mode]
            if name in spec.grid:
                values = np.unique(x)
                groups = [y[x == v] for v in values]
                ax.plot(values, [np.median(g) for g in groups], "o-", color=color, label=mode)
                ax.fill_between(values, [g.min() for g in groups], [g.max() for g in groups],
                                color=color, alpha=0.2)
            else:
                ax.plot(x, y, ".", color=color, alpha=0.3, markersize=3)
                edges = np.linspace(x.min(), x.max(), 11)
                which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, 9)
                centers, med, lo, hi = [], [], [], []
                for b in range(10):
                    g = y[which == b]
                    if g.size:
                        centers.append(0.5 * (edges[b] + edges[b + 1]))
                        med.append(np.median(g))
                        lo.append(np.percentile(g, 25))
                        hi.append(np.percentile(g, 75))
                ax.plot(centers, med, "-", color=color, label=f"{mode} (median)")
                ax.fill_between(centers, lo, hi, color=color, alpha=0.2)
        ax.set_xlabel(f"{name}: {PARAMETERS[name]}")
        ax.set_ylabel("RMS Cartesian tracking error (mm)")
        ax.set_title(f"{Path(spec.scenario).stem}: RMS tracking error against {name} "
                     f"({len(rows)} runs)")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        path = out / f"rms_vs_{name}.png"
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths


def summary(rows: Sequence[Mapping[str, Any]], spec: SweepSpec) -> str:
    """Per mode: runs, median and max RMS error, median max error."""
    lines = [f"{'mode':16s} {'runs':>5s} {'finite':>6s} {'diverged':>8s} {'median RMS':>11s} "
             f"{'max RMS':>9s} {'median max':>11s}   (mm, of the finite runs)"]
    for mode in spec.modes:
        sel = [r for r in rows if r["mode"] == mode]
        ok = [r for r in sel if r["finite"]]
        rms = np.array([r["rms_error_m"] for r in ok]) * 1e3
        worst = np.array([r["max_error_m"] for r in ok]) * 1e3
        stats = (f"{np.median(rms):11.3f} {np.max(rms):9.3f} {np.median(worst):11.3f}"
                 if ok else f"{'-':>11s} {'-':>9s} {'-':>11s}")
        lines.append(f"{mode:16s} {len(sel):5d} {len(ok):6d} {len(sel) - len(ok):8d} {stats}")
    return "\n".join(lines)


# -- the uwarm sweep verb ----------------------------------------------------------------


def _parse_assignment(text: str, sep: str) -> tuple[str, list[float]]:
    name, eq, values = text.partition("=")
    if not eq or not values:
        raise ValueError(f"{text!r}: expected NAME=VALUES")
    try:
        return name.strip(), [float(v) for v in values.split(sep)]
    except ValueError:
        raise ValueError(f"{text!r}: values must be numbers separated by {sep!r}") from None


def spec_from_args(args: Any) -> SweepSpec:
    """The spec of ``uwarm sweep``: the --spec YAML, then the flags on top of it."""
    data: dict[str, Any] = {}
    if args.spec:
        data = dataclasses.asdict(load_spec(args.spec))
    grid = dict(data.get("grid", {}))
    ranges = dict(data.get("ranges", {}))
    for text in args.grid or ():
        name, values = _parse_assignment(text, ",")
        grid[name] = tuple(values)
        ranges.pop(name, None)
    for text in args.range or ():
        name, values = _parse_assignment(text, ":")
        if len(values) != 2:
            raise ValueError(f"{text!r}: expected NAME=LOW:HIGH")
        ranges[name] = (values[0], values[1])
        grid.pop(name, None)
    data.update(grid=grid, ranges=ranges)
    for key in ("samples", "seed", "steps", "scenario", "batch_size", "modes"):
        value = getattr(args, key, None)
        if value is not None:
            data[key] = value
    return spec_from_mapping(data)


def cmd(args: Any) -> int:
    """``uwarm sweep``: run the spec, write the table and the plots, print a summary."""
    spec = spec_from_args(args)
    base = base_scenario(spec.scenario)
    total = len(spec.points()) * len(spec.modes)
    scheduler = "dask" if args.dask else args.scheduler
    arm = f" of arm {base.description.name!r}" if isinstance(base, ArmScenario) else ""
    print(f"sweep{arm}: {total} runs ({len(spec.points())} points x {len(spec.modes)} modes) "
          f"over {', '.join(spec.names)}; scheduler {scheduler}", file=sys.stderr)
    rows = run_sweep(spec, scheduler=scheduler, workers=args.workers,
                     progress=Progress(total, "sweep"), base=base)
    out = Path(args.out)
    print(f"wrote {write_csv(rows, spec, out / 'sweep.csv', estimate_names(base))}")
    if not args.no_plots:
        for path in plot(rows, spec, out):
            print(f"wrote {path}")
    print(summary(rows, spec))
    return 0
