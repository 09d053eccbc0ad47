"""The paper's Figs. 3-8 and a summary table, from recorded bags alone (MODEL.md 7).

No ROS needed: bags are read with uw_arm_sim.bag.bagio, the end effector comes
from the plant's forward kinematics, plots are drawn with matplotlib's Agg
canvas (no display, no pyplot global state).

A run of a described arm (its bag holds /plant/arm_description) gets the same Fig. 3,
with the end effector of the recorded description (uw_arm_sim.model.dynamics), and one
figure of every estimated parameter against its actual value in a grid of subplots
(``fig4_estimates.png``) in place of Figs. 4-8; its table lists the final estimates
below the errors, one parameter a line.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uw_arm_sim.bag.bagio import bag_arrays
from uw_arm_sim.graph import topics
from uw_arm_sim.model import dynamics
from uw_arm_sim.model.arm import ArmModel, model_from_description
from uw_arm_sim.model.arm_files import description_from_yaml
from uw_arm_sim.model.paper_arm import PAPER_ARM, ArmParams, end_effector

#: Figure number and unit of each estimated parameter (section 5, MODEL.md 4).
PARAMETER_FIGURES = {
    "a1": (4, "kg m²"),
    "a2": (5, "kg m²"),
    "a3": (6, "kg m²"),
    "b1": (7, "N s²/m²"),
    "b2": (8, "N s²/m²"),
}
_STYLES = ("-", "--", "-.", ":")

#: A run: a bag path, or the dict bagio.bag_arrays made of it.
Run = str | Path | Mapping[str, np.ndarray]


def _arrays(run: Run, allow_damaged: bool = False) -> Mapping[str, np.ndarray]:
    return run if isinstance(run, Mapping) else bag_arrays(run, allow_damaged=allow_damaged)


def load_runs(bags: Mapping[str, Run], allow_damaged: bool = False
              ) -> dict[str, Mapping[str, np.ndarray]]:
    """label -> bag arrays, reading each bag once. A damaged bag raises
    integrity.DamagedBagError unless ``allow_damaged`` (then its arrays carry
    ``missing_steps``, which the figures shade and the table names)."""
    return {label: _arrays(run, allow_damaged) for label, run in bags.items()}


def missing_steps(arrays: Mapping[str, np.ndarray]) -> list[tuple[int, int]]:
    """Inclusive step ranges a damaged (or repaired) bag lost."""
    rows = arrays.get("missing_steps")
    return [] if rows is None else [(int(a), int(b)) for a, b in rows]


def _steps_text(ranges: list[tuple[int, int]]) -> str:
    text = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:6])
    return text + (", ..." if len(ranges) > 6 else "")


def _mark(ax: Axes, label: str, arrays: Mapping[str, np.ndarray], color: str,
          stopped: Mapping[str, str]) -> None:
    """Shade the steps a damaged bag lost; mark the last step of a run that stopped."""
    t = arrays.get("t")
    if t is None or not len(t):
        return
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
    for i, (a, b) in enumerate(missing_steps(arrays)):
        ax.axvspan(float(t[0]) + a * dt, float(t[0]) + (b + 1) * dt, color=color, alpha=0.15,
                   label=f"{label}: steps missing" if i == 0 else None)
    if label in stopped:
        ax.axvline(float(t[-1]), color=color, linestyle=":", linewidth=1.5,
                   label=f"{label} stopped at step {len(t) - 1}")


@functools.lru_cache(maxsize=8)
def _model_of_yaml(text: str) -> ArmModel:
    return model_from_description(description_from_yaml(text))


def arm_model(arrays: Mapping[str, np.ndarray]) -> ArmModel | None:
    """The model of the arm a run recorded on /plant/arm_description; None for the paper
    case's plant (which publishes none)."""
    if "arm_description" not in arrays:
        return None
    return _model_of_yaml(str(arrays["arm_description"]))


def is_described(arrays: Mapping[str, np.ndarray]) -> bool:
    """A run of a described arm (not of the paper case's plant and law)."""
    names = arrays.get("estimate_names")
    return "arm_description" in arrays or (
        names is not None and tuple(str(v) for v in names) != topics.ESTIMATE_LABELS)


def estimate_names(arrays: Mapping[str, np.ndarray]) -> list[str]:
    names = arrays.get("estimate_names")
    return [str(v) for v in names] if names is not None else list(topics.ESTIMATE_LABELS)


def tracking_error(
    arrays: Mapping[str, np.ndarray], arm: ArmParams = PAPER_ARM
) -> tuple[np.ndarray, np.ndarray]:
    """(t, |p(q) - p(qd)|) in s and m, over the steps both topics have.

    The end effector is that of the run's recorded arm description if it has one,
    else that of ``arm`` (the paper case's).
    """
    for key in ("t", "q", "qd"):
        if key not in arrays:
            raise ValueError(f"run has no {key!r}: the bag lacks /joint_states or the desired one")
    n = min(len(arrays["q"]), len(arrays["qd"]))
    t, q, qd = arrays["t"][:n], arrays["q"][:n], arrays["qd"][:n]
    td = arrays.get("t_desired")
    if td is not None and (len(td) != len(arrays["t"]) or
                           not np.array_equal(td[:n], arrays["t"][:n])):
        # Steps lost on one topic and not the other (a damaged bag): pair them by time.
        t, iq, iqd = np.intersect1d(arrays["t"], td, assume_unique=True, return_indices=True)
        q, qd = arrays["q"][iq], arrays["qd"][iqd]
    model = arm_model(arrays)
    if model is not None:
        err = dynamics.end_effector(q, model) - dynamics.end_effector(qd, model)
    elif arrays["q"].shape[-1] != 2:
        raise ValueError(f"run of {arrays['q'].shape[-1]} joints has no "
                         f"{topics.ARM_DESCRIPTION}: its arm is unknown")
    else:
        err = end_effector(q, arm) - end_effector(qd, arm)
    return t, np.linalg.norm(err, axis=-1)


def parameter_unit(name: str) -> str:
    """The unit of an n-link estimated parameter (uw_arm_controller.nlink's names)."""
    what = name.rsplit(".", 1)[-1]
    if what.startswith("M") and len(what) == 3:  # 6x6 inertia entry, (angular, linear)
        linear = sum(int(c) >= 3 for c in what[1:])
        return ("kg m²", "kg m", "kg")[linear]
    return {"w": "kg", "wcx": "kg m", "wcy": "kg m", "wcz": "kg m", "b": "N s²/m²",
            "fc": "N m", "fv": "N m s/rad"}.get(what, "")


def _figure(title: str, ylabel: str) -> tuple[Figure, Axes]:
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_title(title)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def figures(bags: Mapping[str, Run], out_dir: str | Path,
            stopped: Mapping[str, str] | None = None) -> list[Path]:
    """Write fig3_tracking_error.png and fig4_a1.png .. fig8_b2.png; return their paths.

    ``bags`` maps a run label (e.g. "adaptive_robust", "baseline") to its bag. Runs of
    a described arm get fig3_tracking_error.png and fig4_estimates.png. ``stopped``:
    label -> why, for runs that ended early; each figure marks their last step, and
    shades the steps a damaged bag lost.
    """
    runs = load_runs(bags)
    stopped = dict(stopped or {})
    if any(is_described(arrays) for arrays in runs.values()):
        return described_figures(runs, out_dir, stopped)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_tracking_figure(runs, out, stopped)]

    for j, name in enumerate(topics.ESTIMATE_LABELS):
        number, unit = PARAMETER_FIGURES[name]
        fig, ax = _figure(
            f"Fig. {number}: {name}, estimate (solid) and actual (dotted)", f"{name} ({unit})"
        )
        for i, (label, arrays) in enumerate(runs.items()):
            color = f"C{i}"
            for key, style, what in (("estimates", "-", "estimate"), ("actual", ":", "actual")):
                if key in arrays and "t" in arrays:
                    n = min(len(arrays[key]), len(arrays["t"]))
                    ax.plot(
                        arrays["t"][:n],
                        arrays[key][:n, j],
                        style,
                        color=color,
                        label=f"{label} {what}",
                    )
            _mark(ax, label, arrays, color, stopped)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
        written.append(out / f"fig{number}_{name}.png")
        fig.savefig(written[-1], dpi=120)
    return written


def _tracking_figure(runs: Mapping[str, Mapping[str, np.ndarray]], out: Path,
                     stopped: Mapping[str, str]) -> Path:
    fig, ax = _figure("Fig. 3: end-effector tracking error", "|p(q) - p(q_d)| (mm)")
    for i, (label, arrays) in enumerate(runs.items()):
        t, err = tracking_error(arrays)
        with np.errstate(invalid="ignore", over="ignore"):
            ax.plot(t, 1e3 * err, _STYLES[i % len(_STYLES)], color=f"C{i}", label=label)
        _mark(ax, label, arrays, f"C{i}", stopped)
    ax.legend()
    path = out / "fig3_tracking_error.png"
    fig.savefig(path, dpi=120)
    return path


def described_figures(runs: Mapping[str, Mapping[str, np.ndarray]],
                      out_dir: str | Path, stopped: Mapping[str, str] | None = None
                      ) -> list[Path]:
    """Fig. 3 and every estimate against its actual value, one subplot each."""
    stopped = dict(stopped or {})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_tracking_figure(runs, out, stopped)]
    names = list(dict.fromkeys(n for arrays in runs.values() for n in estimate_names(arrays)))
    cols = max(1, math.ceil(math.sqrt(len(names))))
    rows = max(1, math.ceil(len(names) / cols))
    fig = Figure(figsize=(2.8 * cols, 2.1 * rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    fig.suptitle("Estimates (solid) and actual values (dotted) against t (s)")
    axes = fig.subplots(rows, cols, squeeze=False)
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        unit = parameter_unit(name)
        ax.set_title(f"{name} ({unit})" if unit else name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
        for i, (label, arrays) in enumerate(runs.items()):
            if name not in estimate_names(arrays) or "t" not in arrays:
                continue
            col = estimate_names(arrays).index(name)
            for key, style, what in (("estimates", "-", "estimate"), ("actual", ":", "actual")):
                if key in arrays:
                    n = min(len(arrays[key]), len(arrays["t"]))
                    ax.plot(arrays["t"][:n], arrays[key][:n, col], style, color=f"C{i}",
                            label=f"{label} {what}")
            _mark(ax, label, arrays, f"C{i}", stopped)
    for j in range(len(names), rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=min(4, len(handles)),
                   fontsize=8)
    written.append(out / "fig4_estimates.png")
    fig.savefig(written[-1], dpi=100)
    return written


def _aligned(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = [
        "  ".join(
            cell.ljust(w) if c == 0 else cell.rjust(w)
            for c, (cell, w) in enumerate(zip(row, widths, strict=True))
        )
        for row in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return lines


def _errors(arrays: Mapping[str, np.ndarray]) -> tuple[int, float, float]:
    """(steps, RMS, max) of the Cartesian tracking error, m."""
    _, err = tracking_error(arrays)
    with np.errstate(invalid="ignore", over="ignore"):
        rms = np.sqrt(np.mean(err**2)) if err.size else np.nan
        peak = err.max() if err.size else np.nan
    return err.size, float(rms), float(peak)


def _final(arrays: Mapping[str, np.ndarray], key: str, name: str) -> str:
    """The last value of parameter ``name`` in ``arrays[key]``, formatted ("-" if none)."""
    values, names = arrays.get(key), estimate_names(arrays)
    if values is None or not len(values) or name not in names:
        return "-"
    text = f"{values[-1, names.index(name)]:.4f}"
    return "0.0000" if text == "-0.0000" else text  # a rounding residue is no sign


def _error_cells(label: str, arrays: Mapping[str, np.ndarray],
                 stopped: Mapping[str, str]) -> list[str]:
    """steps, RMS and max (mm) cells of a run; a run that stopped early, diverged or
    whose bag is incomplete (bagio.bag_arrays) shows that in place of its errors."""
    steps, rms, peak = _errors(arrays)
    if label in stopped:
        return [str(steps), f"stopped at step {max(steps - 1, 0)}", "-"]
    if "incomplete" in arrays:  # messages lost on the way: no error of it is the run's
        return [str(steps), "incomplete", "-"]
    if not (math.isfinite(rms) and math.isfinite(peak)):
        return [str(steps), "diverged", "-"]
    lost = sum(b - a + 1 for a, b in missing_steps(arrays))
    return [f"{steps} ({lost} missing)" if lost else str(steps), f"{1e3 * rms:.3f}",
            f"{1e3 * peak:.3f}"]


def _notes(runs: Mapping[str, Mapping[str, np.ndarray]], stopped: Mapping[str, str]
           ) -> list[str]:
    """What the table's cells cannot say: why a run stopped, which steps a bag lost."""
    lines = []
    for label, arrays in runs.items():
        if label in stopped:
            lines.append(f"{label}: {stopped[label]}")
        if "incomplete" in arrays:
            lines.append(f"{label}: {arrays['incomplete']}")
        ranges = missing_steps(arrays)
        if ranges:
            lines.append(f"{label}: steps {_steps_text(ranges)} missing (damaged bag); the "
                         "errors are over the steps that are there")
    return lines


def described_table(runs: Mapping[str, Mapping[str, np.ndarray]],
                    stopped: Mapping[str, str] | None = None) -> str:
    """Per run: steps, RMS and max error (mm), how many estimates; then per parameter
    its final estimate in each run and its actual value at the first run's last step."""
    stopped = dict(stopped or {})
    rows = [["run", "steps", "rms err (mm)", "max err (mm)", "estimates"]]
    for label, arrays in runs.items():
        rows.append([label, *_error_cells(label, arrays, stopped),
                     str(len(estimate_names(arrays)))])
    lines = _aligned(rows) + _notes(runs, stopped)
    names = list(dict.fromkeys(n for arrays in runs.values() for n in estimate_names(arrays)))
    first = next(iter(runs.values()), {})
    actual = first.get("actual")
    header = ["final estimate", *runs, *(["actual"] if actual is not None else [])]
    table = [header]
    for name in names:
        row = [name]
        for arrays in runs.values():
            row.append(_final(arrays, "estimates", name))
        if actual is not None:
            row.append(_final(first, "actual", name))
        table.append(row)
    return "\n".join([*lines, "", *_aligned(table)])


def summary_table(bags: Mapping[str, Run], stopped: Mapping[str, str] | None = None) -> str:
    """Per run: RMS and max Cartesian tracking error (mm) and final a1..b2, aligned.

    Runs of a described arm: :func:`described_table`. A run in ``stopped`` (label ->
    why) shows "stopped at step k" in place of its errors, and why below the table.
    """
    runs = load_runs(bags)
    stopped = dict(stopped or {})
    if any(is_described(arrays) for arrays in runs.values()):
        return described_table(runs, stopped)
    header = ["run", "steps", "rms err (mm)", "max err (mm)", *topics.ESTIMATE_LABELS]
    rows = [header]
    for label, arrays in runs.items():
        final = arrays["estimates"][-1] if len(arrays.get("estimates", ())) else []
        est = [f"{v:.4f}" for v in final] or ["-"] * len(topics.ESTIMATE_LABELS)
        rows.append([label, *_error_cells(label, arrays, stopped), *est])
    return "\n".join(_aligned(rows) + _notes(runs, stopped))
