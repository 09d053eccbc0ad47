"""What a sweep runs: its spec (a grid and/or seeded Monte Carlo ranges, the modes, the
run length), and each point made a scenario of the paper case or of a described arm.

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

or ``uwarm sweep --grid K=5,10,20 --range current_speed=0:1 --samples 16``. The swept
parameters are :data:`~uw_arm_sim.experiment.sweep.parameters.PARAMETERS`.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uw_arm_controller import nlink
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import ArmScenario, arm_name_of, load_arm_scenario
from uw_arm_sim.experiment.scenario import Scenario, load_scenario, scenario_path
from uw_arm_sim.experiment.sweep.parameters import PARAMETERS
from uw_arm_sim.graph import topics
from uw_arm_sim.model.arm_files import speed_bound
from uw_arm_sim.model.text import plain
from uw_ocean_env import ocean

#: The paper case's estimated parameters, a row's a_hat_* and actual_* columns.
ESTIMATES = topics.ESTIMATE_LABELS


def _check_names(names: Iterable[str]) -> None:
    unknown = sorted(set(names) - set(PARAMETERS))
    if unknown:
        raise ValueError(f"unknown sweep parameters {unknown}; known: {', '.join(PARAMETERS)}")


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


def base_scenario(name_or_path: str) -> Scenario | ArmScenario:
    """The sweep's base: the paper case's scenario, or a described arm's."""
    path = scenario_path(name_or_path)
    return load_arm_scenario(path) if arm_name_of(path) else load_scenario(path)


def estimate_names(base: Scenario | ArmScenario) -> tuple[str, ...]:
    """The estimated parameters a row reports: a1..b2, or the described arm's."""
    return arm_loop.structure(base).names if isinstance(base, ArmScenario) else ESTIMATES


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
