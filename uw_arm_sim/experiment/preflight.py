"""``./run.sh``'s check of its scenario before any node starts. ROS-free.

``python -m uw_arm_sim.experiment.preflight SCENARIO [MODE...]`` resolves SCENARIO (a
shipped name or a parameters file) and loads it as the nodes will, for every controller
mode run.sh will run (default: :data:`MODES`), arm file included; it prints the file's
resolved path and exits 0, or prints one line naming what is wrong, as the user wrote
it, and exits 2 (the nodes' status for a bad parameter). No traceback.
"""
from __future__ import annotations

import sys
from pathlib import Path

import yaml

#: The runs of the paper's experiment, in the order run.sh runs them.
MODES = ("adaptive_robust", "baseline")


def check(scenario: str, modes: tuple[str, ...] = MODES) -> Path:
    """The resolved parameters file of ``scenario``; ValueError/OSError naming the problem
    (a mode the scenario's law does not have, e.g. true_model for the paper case)."""
    from uw_arm_sim.experiment.arm_scenario import arm_name_of, load_arm_scenario
    from uw_arm_sim.experiment.scenario import load_scenario, scenario_path
    from uw_arm_sim.model.sea import check_unbroken

    path = scenario_path(scenario).resolve()
    for mode in modes:
        sc = load_arm_scenario(path, mode=mode) if arm_name_of(path) else \
            load_scenario(path, mode=mode)
        check_unbroken(sc.ocean)  # as the ocean node refuses it
    return path


def _clean(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0] if isinstance(err, yaml.YAMLError) else " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 1:
        print("run.sh: expected one SCENARIO", file=sys.stderr)
        return 2
    try:
        print(check(args[0], tuple(args[1:]) or MODES))
    except (ValueError, OSError, KeyError, TypeError, yaml.YAMLError) as err:
        print(f"run.sh: scenario {args[0]}: {_clean(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C while checking: no traceback
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
