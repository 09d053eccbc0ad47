"""./run.sh runs a described arm's scenario through the node graph, end to end.

A short copy of ``config/three_link.yaml`` (strip theory, 15 hydro points), and of
``config/alpha5.yaml`` (an arm from its URDF, on the derived default gains): both runs
recorded, the figures drawn from the bags alone, the table printed, exit status 0.
"""
from __future__ import annotations

import shutil
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.harness.lockstep import patient

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parent.parent
STEPS = 120


@pytest.mark.parametrize("shipped", ["three_link", "alpha5"])
def test_run_sh_runs_an_arm_scenario_records_plots_and_tabulates(tmp_path, ros_env, shipped):
    name = f"test_run_sh_arm_{uuid.uuid4().hex[:8]}"
    scenario = tmp_path / f"{name}.yaml"
    text = (REPO / "config" / f"{shipped}.yaml").read_text()
    assert "    steps: 3000\n" in text
    scenario.write_text(patient(text.replace("    steps: 3000\n", f"    steps: {STEPS}\n")))
    bags, figures = REPO / "bags" / name, REPO / "figures" / name
    try:
        run = subprocess.run(["bash", str(REPO / "run.sh"), str(scenario)], env=ros_env,
                             capture_output=True, text=True, timeout=600,
                             stdin=subprocess.DEVNULL)
        out = run.stdout + run.stderr
        assert run.returncode == 0, out
        for mode in ("adaptive_robust", "baseline"):
            assert any(line.split()[:2] == [mode, str(STEPS + 1)]
                       for line in run.stdout.splitlines()), run.stdout
            arrays = bagio.bag_arrays(bags / mode)
            ref = arm_loop.simulate(load_arm_scenario(scenario, mode=mode))
            assert_allclose(arrays["q"], ref["q"], rtol=0, atol=1e-12)
        assert (figures / "fig3_tracking_error.png").stat().st_size > 10_000
        assert (figures / "fig4_estimates.png").stat().st_size > 10_000
        assert np.isfinite(ref["theta_hat"]).all()
    finally:
        shutil.rmtree(bags, ignore_errors=True)
        shutil.rmtree(figures, ignore_errors=True)
