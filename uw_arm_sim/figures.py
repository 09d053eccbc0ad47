"""The paper's Figs. 3-8 and a summary table, from recorded bags alone (MODEL.md 7).

No ROS needed: bags are read with uw_arm_sim.bagio, the end effector comes
from the plant's forward kinematics, plots are drawn with matplotlib's Agg
canvas (no display, no pyplot global state).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uw_arm_sim import topics
from uw_arm_sim.bagio import bag_arrays
from uw_arm_sim.plant import PAPER_ARM, ArmParams, end_effector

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


def tracking_error(
    arrays: Mapping[str, np.ndarray], arm: ArmParams = PAPER_ARM
) -> tuple[np.ndarray, np.ndarray]:
    """(t, |p(q) - p(qd)|) in s and m, over the steps both topics have."""
    for key in ("t", "q", "qd"):
        if key not in arrays:
            raise ValueError(f"run has no {key!r}: the bag lacks /joint_states or the desired one")
    n = min(len(arrays["q"]), len(arrays["qd"]))
    err = end_effector(arrays["q"][:n], arm) - end_effector(arrays["qd"][:n], arm)
    return arrays["t"][:n], np.linalg.norm(err, axis=-1)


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

    ``bags`` maps a run label (e.g. "adaptive_robust", "baseline") to its bag.
    """
    runs = load_runs(bags)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    fig, ax = _figure("Fig. 3: end-effector tracking error", "|p(q) - p(q_d)| (mm)")
    for i, (label, arrays) in enumerate(runs.items()):
        t, err = tracking_error(arrays)
        ax.plot(t, 1e3 * err, _STYLES[i % len(_STYLES)], label=label)
    ax.legend()
    written.append(out / "fig3_tracking_error.png")
    fig.savefig(written[-1], dpi=120)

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


def summary_table(bags: Mapping[str, Run]) -> str:
    """Per run: RMS and max Cartesian tracking error (mm) and final a1..b2, aligned."""
    header = ["run", "steps", "rms err (mm)", "max err (mm)", *topics.ESTIMATE_LABELS]
    rows = [header]
    for label, arrays in load_runs(bags).items():
        _, err = tracking_error(arrays)
        final = arrays["estimates"][-1] if len(arrays.get("estimates", ())) else []
        est = [f"{v:.4f}" for v in final] or ["-"] * len(topics.ESTIMATE_LABELS)
        rms = np.sqrt(np.mean(err**2)) if err.size else np.nan
        peak = err.max() if err.size else np.nan
        rows.append([label, str(err.size), f"{1e3 * rms:.3f}", f"{1e3 * peak:.3f}", *est])
    widths = [max(len(r[c]) for r in rows) for c in range(len(header))]
    lines = [
        "  ".join(
            cell.ljust(w) if c == 0 else cell.rjust(w)
            for c, (cell, w) in enumerate(zip(row, widths, strict=True))
        )
        for row in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
