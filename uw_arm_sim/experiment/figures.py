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


def _arrays(run: Run) -> Mapping[str, np.ndarray]:
    return run if isinstance(run, Mapping) else bag_arrays(run)


def load_runs(bags: Mapping[str, Run]) -> dict[str, Mapping[str, np.ndarray]]:
    """label -> bag arrays, reading each bag once."""
    return {label: _arrays(run) for label, run in bags.items()}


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
    model = arm_model(arrays)
    if model is not None:
        err = dynamics.end_effector(arrays["q"][:n], model) - dynamics.end_effector(
            arrays["qd"][:n], model)
    elif arrays["q"].shape[-1] != 2:
        raise ValueError(f"run of {arrays['q'].shape[-1]} joints has no "
                         f"{topics.ARM_DESCRIPTION}: its arm is unknown")
    else:
        err = end_effector(arrays["q"][:n], arm) - end_effector(arrays["qd"][:n], arm)
    return arrays["t"][:n], np.linalg.norm(err, axis=-1)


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


def figures(bags: Mapping[str, Run], out_dir: str | Path) -> list[Path]:
    """Write fig3_tracking_error.png and fig4_a1.png .. fig8_b2.png; return their paths.

    ``bags`` maps a run label (e.g. "adaptive_robust", "baseline") to its bag. Runs of
    a described arm get fig3_tracking_error.png and fig4_estimates.png.
    """
    runs = load_runs(bags)
    if any(is_described(arrays) for arrays in runs.values()):
        return described_figures(runs, out_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_tracking_figure(runs, out)]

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
        ax.legend()
        written.append(out / f"fig{number}_{name}.png")
        fig.savefig(written[-1], dpi=120)
    return written


def _tracking_figure(runs: Mapping[str, Mapping[str, np.ndarray]], out: Path) -> Path:
    fig, ax = _figure("Fig. 3: end-effector tracking error", "|p(q) - p(q_d)| (mm)")
    for i, (label, arrays) in enumerate(runs.items()):
        t, err = tracking_error(arrays)
        ax.plot(t, 1e3 * err, _STYLES[i % len(_STYLES)], label=label)
    ax.legend()
    path = out / "fig3_tracking_error.png"
    fig.savefig(path, dpi=120)
    return path


def described_figures(runs: Mapping[str, Mapping[str, np.ndarray]],
                      out_dir: str | Path) -> list[Path]:
    """Fig. 3 and every estimate against its actual value, one subplot each."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_tracking_figure(runs, out)]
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


def described_table(runs: Mapping[str, Mapping[str, np.ndarray]]) -> str:
    """Per run: steps, RMS and max error (mm), how many estimates; then per parameter
    its final estimate in each run and its actual value at the first run's last step."""
    rows = [["run", "steps", "rms err (mm)", "max err (mm)", "estimates"]]
    for label, arrays in runs.items():
        steps, rms, peak = _errors(arrays)
        rows.append([label, str(steps), f"{1e3 * rms:.3f}", f"{1e3 * peak:.3f}",
                     str(len(estimate_names(arrays)))])
    lines = _aligned(rows)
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


def summary_table(bags: Mapping[str, Run]) -> str:
    """Per run: RMS and max Cartesian tracking error (mm) and final a1..b2, aligned.

    Runs of a described arm: :func:`described_table`.
    """
    runs = load_runs(bags)
    if any(is_described(arrays) for arrays in runs.values()):
        return described_table(runs)
    header = ["run", "steps", "rms err (mm)", "max err (mm)", *topics.ESTIMATE_LABELS]
    rows = [header]
    for label, arrays in runs.items():
        steps, rms, peak = _errors(arrays)
        final = arrays["estimates"][-1] if len(arrays.get("estimates", ())) else []
        est = [f"{v:.4f}" for v in final] or ["-"] * len(topics.ESTIMATE_LABELS)
        rows.append([label, str(steps), f"{1e3 * rms:.3f}", f"{1e3 * peak:.3f}", *est])
    return "\n".join(_aligned(rows))
