"""A sweep's outputs: the table (``sweep.csv``, one row per run, floats that round-trip),
the RMS error against each swept parameter (``rms_vs_<name>.png``) and a summary.
"""
from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uw_arm_controller import nlink
from uw_arm_sim.experiment.sweep.parameters import PARAMETERS
from uw_arm_sim.experiment.sweep.spec import ESTIMATES, SweepSpec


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
