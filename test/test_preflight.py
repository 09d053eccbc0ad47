"""run.sh's scenario check (uw_arm_sim.experiment.preflight) for the modes it will run."""
from __future__ import annotations

from uw_arm_sim.experiment import preflight


def test_the_modes_run_sh_runs_are_checked_before_any_node_starts(capsys):
    assert preflight.main(["four_link", "adaptive_robust", "baseline", "true_model"]) == 0
    assert capsys.readouterr().out.strip().endswith("config/four_link.yaml")
    assert preflight.main(["paper_case"]) == 0  # the two of the paper's experiment
    capsys.readouterr()
    assert preflight.main(["paper_case", "true_model"]) == 2  # the paper's law has none
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "mode must be one of" in err and "true_model" in err
    assert preflight.main(["four_link", "psychic"]) == 2
    assert "psychic" in capsys.readouterr().err
