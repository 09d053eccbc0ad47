"""./run.sh stopped mid-run (Ctrl-C on its process group, or SIGTERM to it) loses nothing.

Every node of the graph ends before run.sh does (no process of the run is left,
found by a token in their environment), and the bag being recorded is closed:
it passes ``pymcap-cli doctor`` and holds the run up to the stop, equal to the
one-process reference.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
from graph_harness import PARAMS, assert_bag_is_reference, reference, topic_counts
from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import topics

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parent.parent
PYMCAP = Path(sys.prefix) / "bin" / "pymcap-cli"
TOKEN_VAR = "UWARM_RUN_SH_TEST"


def processes_with(token: str) -> dict[int, str]:
    """pid -> command line of every process whose environment holds TOKEN_VAR=token."""
    needle = f"{TOKEN_VAR}={token}".encode()
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                found[int(entry.name)] = (entry / "cmdline").read_bytes().replace(
                    b"\0", b" ").decode(errors="replace")[:200]
        except OSError:  # gone meanwhile, or a kernel thread
            continue
    return found


def messages_on_disk(mcap: Path) -> int:
    n = 0
    try:
        with mcap.open("rb") as stream:
            for record in StreamReader(stream).records:
                n += isinstance(record, Message)
    except (OSError, McapError, EOFError, ValueError):
        pass
    return n


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_run_sh_stopped_mid_run_ends_every_node_and_closes_the_bag(tmp_path, ros_env, how):
    # A scenario of its own name, so the bags land in bags/<name>/ and nowhere else.
    name = f"test_run_sh_{uuid.uuid4().hex[:8]}"
    scenario = tmp_path / f"{name}.yaml"
    shutil.copy(PARAMS, scenario)
    bags = REPO / "bags" / name
    bag = bags / "adaptive_robust"
    token = uuid.uuid4().hex
    log = tmp_path / "run.log"
    env = {**ros_env, TOKEN_VAR: token}
    with log.open("wb") as out:
        run = subprocess.Popen(["bash", str(REPO / "run.sh"), str(scenario)], env=env,
                               stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                               start_new_session=True)  # its own group, as in a terminal
    try:
        # Mid-run: the plant is stepping and the recorder has flushed chunks.
        deadline = time.monotonic() + 300  # run.sh sets up the venv first
        on_disk = 0
        while on_disk < 500:
            assert run.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
            on_disk = max([messages_on_disk(m) for m in bag.glob("*.mcap")], default=0)
        assert "peers matched" in log.read_text()
        if how == "ctrl-c":  # the terminal sends SIGINT to the whole foreground group
            os.killpg(run.pid, signal.SIGINT)
        else:
            run.send_signal(signal.SIGTERM)
        rc = run.wait(timeout=90)
        left = processes_with(token)
        text = log.read_text()

        assert rc == (130 if how == "ctrl-c" else 143), text
        assert left == {}, f"left running after run.sh ended: {left}\n{text}"
        assert "every node stopped" in text
        assert not (bags / "baseline").exists()  # it stopped during the first run

        (mcap,) = bag.glob("*.mcap")
        assert (bag / "metadata.yaml").is_file()
        doctor = subprocess.run([str(PYMCAP), "doctor", "--format", "jsonl", str(mcap)],
                                capture_output=True, text=True, timeout=120)
        records = [json.loads(x) for x in doctor.stdout.splitlines() if x.startswith("{")]
        (summary,) = [r for r in records if r["type"] == "summary"]
        assert doctor.returncode == 0 and summary["errors"] == 0, doctor.stdout
        # Nothing published before the stop is missing: every topic to within the
        # step in flight, and that much is the reference run.
        counts = topic_counts(bag)  # the graph topics; on_disk counted every topic
        events = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}.get(
            topics.PARAMETER_EVENTS, 0)
        assert sum(counts.values()) + events >= on_disk, (counts, events)
        assert max(counts.values()) - min(counts.values()) <= 2, counts
        assert_bag_is_reference(bag, reference("adaptive_robust", 3000),
                                steps=min(counts.values()) - 1)
    finally:
        if run.poll() is None:
            os.killpg(run.pid, signal.SIGKILL)
            run.wait()
        for pid in processes_with(token):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        shutil.rmtree(bags, ignore_errors=True)


def test_one_ctrl_c_reaching_the_recorder_twice_does_not_cut_its_drain(tmp_path, context,
                                                                       monkeypatch):
    """A terminal's Ctrl-C reaches the recorder and run.sh, which passes it on: one stop."""
    from rclpy.parameter import Parameter

    from uw_arm_sim.bag import recorder as recorder_module

    node = recorder_module.Recorder(
        context=context, parameter_overrides=[Parameter("bag_path", value=str(tmp_path / "b"))])
    clock = iter([100.0, 100.0 + recorder_module.SAME_STOP_S / 2,
                  100.0 + 2 * recorder_module.SAME_STOP_S])
    monkeypatch.setattr(recorder_module.time, "monotonic", lambda: next(clock))
    try:
        node.request_stop()
        node.request_stop()  # the same keypress, passed on by run.sh
        assert node.stop_requested and not node.abort_drain
        node.request_stop()  # a second keypress, later: cut the drain short
        assert node.abort_drain
    finally:
        monkeypatch.undo()
        node.close()
        node.destroy_node()
