"""Shared fixtures: every test gets a ROS domain of its own.

Graph topics are transient-local, so a node left over from one test would hand
its history to the next one on the same domain. test.sh gives the run a
domain; each test here takes the next one in a block of its own.
"""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy

# Fast DDS maps domains 0..232 to ports; the run's ROS_DOMAIN_ID picks a block of 16.
_BASE = 100 + (int(os.environ.get("ROS_DOMAIN_ID", "0")) % 8) * 16
_NEXT = itertools.count()


@pytest.fixture
def domain_id() -> int:
    return _BASE + next(_NEXT) % 16


@pytest.fixture
def ros_env(domain_id: int) -> dict[str, str]:
    """The environment for executables started as processes, on the test's domain."""
    return {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.fixture
def context(domain_id: int):
    """A private rclpy context on the test's domain."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


LIB = Path(sys.prefix) / "lib" / "uw_arm"
PAPER_PARAMS = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"


@pytest.fixture
def launch(ros_env: dict[str, str]):
    """Start installed executables as processes on the test's domain; all killed at the end.

    ``launch("plant", "-p", "plant:steps:=10")`` runs ``lib/uw_arm/plant --ros-args
    --params-file config/paper_case.yaml -p plant:steps:=10``.
    """
    procs: list[subprocess.Popen] = []

    def start(executable: str, *ros_args: str, params: Path | None = PAPER_PARAMS,
              **popen: object) -> subprocess.Popen:
        args = ["--ros-args", *(["--params-file", str(params)] if params else []), *ros_args]
        proc = subprocess.Popen([LIB / executable, *args], env=ros_env, **popen)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
