"""A failure is a failure in the table and the figures: a run that stopped early shows
"stopped at step k" in place of its errors and why below; its last step is marked; a
diverged (non-finite) run is called that; a damaged run's lost steps are named."""
from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uw_arm_sim.experiment import figures


def run(steps: int, blow_up: bool = False) -> dict[str, np.ndarray]:
    t = np.arange(steps) * 1e-3
    q = np.stack([0.1 * np.sin(t), 0.1 * np.cos(t)], axis=-1)
    qd = q + 1e-3
    if blow_up:
        q[-1] = np.nan
    return {"t": t, "q": q, "qd": qd, "t_desired": t,
            "estimates": np.ones((steps, 5)), "actual": np.ones((steps, 5))}


def test_the_table_says_which_run_stopped_where_and_why():
    runs = {"adaptive_robust": run(246), "baseline": run(3001)}
    why = "diverged in the step from 245 to 246: joint 2 speed 21.3 rad/s > 20"
    table = figures.summary_table(runs, stopped={"adaptive_robust": why})
    rows = {line.split()[0]: line for line in table.splitlines()[2:4]}
    assert rows["adaptive_robust"].split()[1:5] == ["246", "stopped", "at", "step"]
    assert "stopped at step 245" in rows["adaptive_robust"]
    assert "mm" not in rows["adaptive_robust"] and " 14." not in rows["adaptive_robust"]
    assert f"adaptive_robust: {why}" in table
    assert rows["baseline"].split()[1] == "3001"


def test_a_non_finite_run_is_called_diverged():
    table = figures.summary_table({"a": run(100, blow_up=True)})
    assert table.splitlines()[2].split()[:3] == ["a", "100", "diverged"]


def test_lost_steps_of_a_damaged_bag_are_named():
    arrays = run(950)
    arrays["missing_steps"] = np.array([[500, 549]])
    table = figures.summary_table({"a": arrays})
    assert table.splitlines()[2].split()[1:4] == ["950", "(50", "missing)"]
    assert "a: steps 500-549 missing (damaged bag)" in table


def test_the_figures_mark_the_stopped_runs_last_step(tmp_path):
    runs = {"adaptive_robust": run(246), "baseline": run(3001)}
    paths = figures.figures(runs, tmp_path, stopped={"adaptive_robust": "diverged"})
    assert [p.name for p in paths] == ["fig3_tracking_error.png", "fig4_a1.png", "fig5_a2.png",
                                       "fig6_a3.png", "fig7_b1.png", "fig8_b2.png"]
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    figures._mark(ax, "adaptive_robust", runs["adaptive_robust"], "C0",
                  {"adaptive_robust": "diverged"})
    (line,) = [x for x in ax.get_lines() if "stopped" in str(x.get_label())]
    assert line.get_label() == "adaptive_robust stopped at step 245"
    assert np.allclose(line.get_xdata(), 0.245, atol=1e-12)
