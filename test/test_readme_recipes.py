"""The documented multi-command recipes work as written and give what they say they give.

Each ``<!-- recipe: NAME -->`` code block of docs/tools.md is run, exactly as written, by
bash in a directory laid out as the repository (``.venv`` and ``config`` linked, a
``bags/paper_case`` of two full 3,001-step runs made through the node graph), with
``uwarm`` on PATH as ``source scripts/setup_venv.sh`` puts it; then its claimed result
is checked: re-simulation bit for bit, echo gets all 3,001 messages, a recorder gets
every message of a replay, a sweep writes its table and plots.
"""
from __future__ import annotations

import csv
import re
import subprocess
from pathlib import Path

import pytest
from conftest import DOMAINS

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import run_graph, topic_counts
from uw_arm_sim.harness.processes import Processes

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.process

RECIPES = REPO / "docs" / "tools.md"
STEPS = 3000
RECIPE_S = 180.0  # a recipe's deadline; each takes 5-40 s here


def recipes() -> dict[str, str]:
    """name -> the shell text of each marked recipe of docs/tools.md."""
    found = re.findall(r"<!-- recipe: ([\w-]+) -->\n```sh\n(.*?)```", RECIPES.read_text(),
                       flags=re.S)
    return dict(found)


def test_the_docs_mark_their_recipes():
    assert sorted(recipes()) == ["play-into-echo", "record", "resimulation", "sweep"]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A directory laid out as the repository, with bags/paper_case of two full runs."""
    work = tmp_path_factory.mktemp("readme")
    for name in (".venv", "config"):
        (work / name).symlink_to(REPO / name)
    domain = DOMAINS.take()
    DOMAINS.had_processes.add(domain)
    env = {**_env(), "ROS_DOMAIN_ID": str(domain)}
    try:
        for mode in ("adaptive_robust", "baseline"):
            run_graph(work / "bags" / "paper_case" / mode, mode, env, steps=STEPS,
                      timeout=300)
    finally:
        DOMAINS.give_back(domain)
    return work


def _env() -> dict[str, str]:
    import os

    path = f"{REPO / '.venv' / 'bin'}{os.pathsep}{os.environ['PATH']}"
    return {**os.environ, "PATH": path, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def run_recipe(name: str, workdir: Path, ros_env: dict[str, str]) -> str:
    """The recipe's stdout, once it ended with status 0; whatever it left is stopped."""
    processes = Processes({**_env(), "ROS_DOMAIN_ID": ros_env["ROS_DOMAIN_ID"]})
    out, err = workdir / f"{name}.out", workdir / f"{name}.err"
    with out.open("wb") as stdout, err.open("wb") as stderr:
        proc = processes.start(["bash", "-e", "-c", recipes()[name]], cwd=workdir,
                               stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL)
    try:
        rc = proc.wait(timeout=RECIPE_S)
    finally:
        processes.stop(grace=10.0)
    assert rc == 0, out.read_text() + err.read_text()
    assert processes.left_running() == [], err.read_text()
    return out.read_text()


def test_resimulation_reproduces_the_recorded_run_bit_for_bit(workdir, ros_env):
    out = run_recipe("resimulation", workdir, ros_env)
    assert out.strip().splitlines()[-1] == "bit for bit: True", out
    assert topic_counts(workdir / "bags" / "resim")[topics.JOINT_STATES] == STEPS + 1


def test_play_into_echo_delivers_every_message(workdir, ros_env):
    out = run_recipe("play-into-echo", workdir, ros_env)
    assert out.strip().splitlines()[-1] == str(STEPS + 1), out
    lines = (workdir / "estimates.csv").read_text().splitlines()
    recorded = bagio.bag_arrays(workdir / "bags" / "paper_case" / "baseline")["estimates"]
    assert len(lines) == len(recorded) == STEPS + 1


def test_a_recorder_gets_every_message_of_a_replay(workdir, ros_env):
    out = run_recipe("record", workdir, ros_env)
    assert topic_counts(workdir / "bags" / "replayed") == \
        dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1)
    for topic in topics.GRAPH_TOPICS:
        assert re.search(rf"Topic: {re.escape(topic)} +\|.*\| Count: {STEPS + 1} ", out), out


def test_the_sweep_writes_its_table_and_plots(workdir, ros_env):
    run_recipe("sweep", workdir, ros_env)
    rows = list(csv.DictReader((workdir / "sweep" / "sweep.csv").open()))
    assert len(rows) == 36
    assert {r["mode"] for r in rows} == {"adaptive_robust", "baseline"}
    assert all(r["finite"] == "True" for r in rows)
    for name in ("K", "wave_amplitude"):
        assert (workdir / "sweep" / f"rms_vs_{name}.png").stat().st_size > 0
