"""Integration: the real executables as processes, in lockstep, recorded.

No ros2 launch: each node is started from <prefix>/lib/uw_arm/ as run.sh does,
on the test's own ROS domain.
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import load_scenario
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import PARAMS, run_graph
from uw_arm_sim.model import paper_arm, urdf

pytestmark = pytest.mark.process

STEPS = 300


@pytest.fixture(scope="module")
def reference():
    """The one-process runs of the same scenario, cut to STEPS."""
    runs = {}
    for mode in ("adaptive_robust", "baseline"):
        sc = load_scenario(PARAMS, mode=mode)
        runs[mode] = simulate(dataclasses.replace(
            sc, run=dataclasses.replace(sc.run, steps=STEPS)))
    return runs


@pytest.mark.parametrize("mode", ["adaptive_robust", "baseline"])
def test_process_graph_equals_the_one_process_reference(tmp_path, ros_env, reference, mode):
    bag = tmp_path / mode
    run_graph(bag, mode, ros_env)

    info = bagio.bag_info(bag)
    counts = {t["name"]: t["count"] for t in info["topics"]}
    assert {t: counts[t] for t in topics.GRAPH_TOPICS} == dict.fromkeys(
        topics.GRAPH_TOPICS, STEPS + 1)
    assert counts[topics.ROBOT_DESCRIPTION] == 1  # the paper arm as URDF, recorded

    run, ref = bagio.bag_arrays(bag), reference[mode]
    assert str(run["robot_description"]) == urdf.description_urdf(
        urdf.paper_description_of(paper_arm.ArmParams()))
    assert_array_equal(run["t"], ref["t"])  # ns / 1e9 of the same integers: exact
    for key, ref_key in (("q", "q"), ("dq", "dq"), ("effort", "effort"), ("commands", "tau"),
                         ("estimates", "a_hat"), ("actual", "actual"), ("qd", "qd"),
                         ("dqd", "dqd"), ("hydro_points", "points"), ("current", "current"),
                         ("wave", "wave")):
        assert_allclose(run[key], ref[ref_key], rtol=0, atol=1e-12, err_msg=key)


def test_bag_reads_back_and_passes_doctor(tmp_path, ros_env):
    bag = tmp_path / "run"
    run_graph(bag, "adaptive_robust", ros_env, steps=50)
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    assert set(topics.GRAPH_TOPICS) <= {c.topic for c in summary.channels.values()}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    counts = {summary.channels[i].topic: n
              for i, n in summary.statistics.channel_message_counts.items()}
    assert {t: counts[t] for t in topics.GRAPH_TOPICS} == dict.fromkeys(topics.GRAPH_TOPICS, 51)
    doctor = subprocess.run([Path(sys.prefix) / "bin" / "pymcap-cli", "doctor", mcap_file],
                            capture_output=True, text=True)
    assert doctor.returncode == 0, doctor.stdout + doctor.stderr
    log_times = [t for t, _ in bagio.read_bag(bag)[topics.CLOCK]]
    assert_array_equal(np.diff(log_times), 1_000_000)


def test_same_run_twice_gives_the_same_numbers(tmp_path, ros_env):
    first, second = tmp_path / "first", tmp_path / "second"
    run_graph(first, "adaptive_robust", ros_env, steps=100)
    run_graph(second, "adaptive_robust", ros_env, steps=100)
    a, b = bagio.bag_arrays(first), bagio.bag_arrays(second)
    assert a.keys() == b.keys()
    # Bits held equal on any machine: the same executables on this machine make the same
    # operations in the same order on the same inputs (lockstep: no message arrives at
    # another step), so a run is deterministic whatever BLAS kernel or libm it loads.
    for key in a:
        assert_array_equal(a[key], b[key], err_msg=key)
