"""The benchmarks still run against the package: every name they import from it exists,
and each one's ``--help`` works.

A benchmark is no test (speed is measured there), so nothing else would notice one that
a move of the package broke (benchmarks/closed_loop.py imported uw_arm_sim.closed_loop
for a while after it moved to uw_arm_sim.experiment).
"""
from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = sorted((REPO / "benchmarks").glob("*.py"))
PACKAGES = ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env")


def project_imports(path: Path) -> list[tuple[int, str, str | None]]:
    """(line, module, name or None) of every import of the project's packages in
    ``path``, top-level and inside functions alike."""
    out: list[tuple[int, str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out += [(node.lineno, node.module, a.name) for a in node.names]
    return [(line, module, name) for line, module, name in out
            if module.split(".")[0] in PACKAGES]


def test_there_are_benchmarks_that_import_the_package() -> None:
    # (netns.py and single_arm.py reach it through lockstep.py, the tests' harness and
    # subprocesses: their --help below covers what they import at the top.)
    assert sum(1 for path in BENCHMARKS if project_imports(path)) >= 6


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_every_name_a_benchmark_imports_from_the_package_exists(path: Path) -> None:
    missing = []
    for line, module, name in project_imports(path):
        try:
            imported = importlib.import_module(module)
        except ImportError as err:
            missing.append(f"{path.name}:{line}: {module} ({err})")
            continue
        if name is not None and not hasattr(imported, name):
            try:
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                missing.append(f"{path.name}:{line}: {module}.{name}")
    assert not missing, "imports that no longer resolve:\n" + "\n".join(missing)


@pytest.mark.parametrize("path", BENCHMARKS, ids=lambda p: p.name)
def test_a_benchmark_starts_and_explains_itself(path: Path) -> None:
    done = subprocess.run([sys.executable, str(path), "--help"], capture_output=True,
                          text=True, timeout=120, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage:"), done.stdout


def test_the_readme_gives_the_real_time_options_the_benchmark_measures() -> None:
    """The README's export line under "Real-time options" is benchmarks/realtime.py's
    RT_OPTIONS, variable for variable: a user who copies it runs what was measured."""
    readme = (REPO / "README.md").read_text()
    section = readme.split("### Real-time options", 1)[1]
    block = section.split("```sh\n", 1)[1].split("```", 1)[0]
    words = block.replace("\\\n", " ").split()
    assert words[0] == "export"
    exported = dict(word.split("=", 1) for word in words[1:])
    tree = ast.parse((REPO / "benchmarks" / "realtime.py").read_text())
    (measured,) = [ast.literal_eval(node.value) for node in ast.walk(tree)
                   if isinstance(node, ast.Assign)
                   and any(getattr(t, "id", None) == "RT_OPTIONS" for t in node.targets)]
    assert exported == measured
