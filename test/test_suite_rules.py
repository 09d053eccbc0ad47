"""The suite's own rules hold: a pure run loads no ROS, a test that starts a process
unmarked fails naming it, and a test that hangs fails at its deadline with its stacks
while the run goes on (conftest.py, pyproject.toml's pytest-timeout settings).

Each case runs pytest in a child process on a small test file in a temporary folder
beside a copy of the suite's conftest.py, with the project's pytest configuration.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

pytestmark = pytest.mark.process

TEST = Path(__file__).resolve().parent
REPO = TEST.parent


def run_pytest(tmp_path: Path, source: str, *args: str) -> subprocess.CompletedProcess:
    """pytest -p no:cacheprovider on ``source`` as tmp_path/test_case.py; its output."""
    shutil.copy(TEST / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_case.py").write_text(textwrap.dedent(source))
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-c",
         str(REPO / "pyproject.toml"), "--rootdir", str(tmp_path), *args,
         str(tmp_path / "test_case.py")],
        cwd=REPO, capture_output=True, text=True, timeout=120)


def test_a_run_of_pure_tests_imports_no_rclpy(tmp_path: Path) -> None:
    out = run_pytest(tmp_path, """
        import sys

        from uw_ocean_env import ocean


        def test_pure():
            assert ocean is not None


        def test_after_it():
            assert "rclpy" not in sys.modules, "the pure run imported rclpy"
    """, "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "2 passed" in out.stdout


def test_an_unmarked_test_that_starts_a_process_fails_naming_it(tmp_path: Path) -> None:
    out = run_pytest(tmp_path, """
        import subprocess

        import pytest


        def test_unmarked():
            subprocess.run(["true"], check=True)


        @pytest.mark.process
        def test_marked():
            subprocess.run(["true"], check=True)
    """, "-q")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "1 error" in out.stdout and "ERROR at teardown of test_unmarked" in out.stdout
    assert "test_unmarked started a process but is not marked 'process'" in out.stdout
    assert "['true']" in out.stdout


def test_a_test_that_hangs_fails_at_its_deadline_with_its_stacks(tmp_path: Path) -> None:
    timeout = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["pytest"][
        "ini_options"]["timeout"]
    assert 60 <= timeout <= 600  # a deadline, longer than the longest process test
    # the same settings with a 12 s deadline (stacks at 7 s), so that this test does not
    # wait for the real one
    out = run_pytest(tmp_path, """
        import threading
        import time


        def test_hangs():
            threading.Event().wait()


        def test_after_it():
            time.sleep(0)
    """, "-q", "-o", "timeout=12")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "1 failed, 1 passed" in out.stdout  # the run went on after the hang
    assert "Timeout" in out.stdout and "test_hangs" in out.stdout
    assert "threading.Event().wait()" in out.stdout  # where it hung
    # every thread's stack (faulthandler, on stderr), the hung test's among them
    assert "most recent call first" in out.stderr and "test_hangs" in out.stderr
