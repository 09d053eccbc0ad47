"""./run.sh: stopped mid-run it loses nothing; a re-run never costs a good bag; its input.

Stopped (Ctrl-C on its process group, SIGTERM to it, or SIGINT to it when it was started
with SIGINT ignored, as a background job of a script is), every node of the graph and
every ``ros2 run`` wrapper ends within a few seconds, before run.sh does (no process of
the run is left, found by a token in their environment); no further run starts; the
bag being recorded is closed (it passes ``pymcap-cli doctor`` and holds the run up to
the stop, equal to the one-process reference) and kept apart, the previous good bag
untouched. A run made to diverge makes run.sh exit 1 and say which run stopped, where
and why; so does a run whose bag lost messages, naming the topics; a completed run
replaces the old bag, which is kept. Bad input is refused with one line and exit status
2 before any node starts.
"""
from __future__ import annotations

import hashlib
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
from graph_harness import assert_bag_is_reference
from mcap.exceptions import McapError
from mcap.records import Message
from mcap.stream_reader import StreamReader

from uw_arm_sim.bag import bagio, integrity
from uw_arm_sim.bag import recorder as recorder_module
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.harness.lockstep import PARAMS, patient, reference, topic_counts
from uw_arm_sim.harness.processes import Processes, ros2, signal_group

pytestmark = pytest.mark.process

REPO = Path(__file__).resolve().parent.parent
PYMCAP = Path(sys.prefix) / "bin" / "pymcap-cli"
TOKEN_VAR = "UWARM_RUN_SH_TEST"
#: "within a few seconds": from the signal to run.sh's exit, every node stopped and the
#: bag closed (measured: 2-5 s on this project's loaded 2-core machines)
STOP_S = 20.0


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


def digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.iterdir())}


def old_bag(path: Path) -> dict[str, str]:
    """A small closed bag standing for an earlier good run; its files' digests."""
    t = bagio.TYPESTORE.types
    with bagio.BagWriter(path) as bag:
        bag.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
        for k in range(10):
            stamp = convert.stamp_from_ns(k * 1_000_000, t["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, k * 1_000_000, t["rosgraph_msgs/msg/Clock"](
                clock=stamp))
    return digest(path)


class Outputs:
    """A scenario of its own name, so bags and figures land in bags/<name>*, figures/<name>*
    and nowhere else; all of them removed at the end."""

    def __init__(self, tmp_path: Path, text: str | None = None) -> None:
        self.name = f"test_run_sh_{uuid.uuid4().hex[:8]}"
        self.scenario = tmp_path / f"{self.name}.yaml"
        self.scenario.write_text(patient(PARAMS.read_text() if text is None else text))
        self.bags = REPO / "bags" / self.name

    def bag(self, kind: str, mode: str = "adaptive_robust") -> Path:
        """kind "": bags/<name>/<mode>; else bags/<name>.<kind>/<mode>."""
        return (REPO / "bags" / (f"{self.name}.{kind}" if kind else self.name)) / mode

    def figures(self, kind: str = "") -> Path:
        return REPO / "figures" / (f"{self.name}.{kind}" if kind else self.name)

    def leftovers(self) -> list[str]:
        return sorted(str(p.relative_to(REPO)) for top in ("bags", "figures")
                      for p in (REPO / top).glob(f"{self.name}*"))

    def remove(self) -> None:
        for top in ("bags", "figures"):
            for p in (REPO / top).glob(f"{self.name}*"):
                shutil.rmtree(p, ignore_errors=True)


def start_run_sh(args: list[str], env: dict[str, str], log: Path,
                 ignore_sigint: bool = False) -> subprocess.Popen:
    """run.sh in a process group of its own, as in a terminal (graph_harness.Processes)."""
    cmd = ["bash", str(REPO / "run.sh"), *args]
    if ignore_sigint:  # as a background job of a script starts: SIGINT ignored
        cmd = ["bash", "-c", 'trap "" INT; exec "$@"', "bash", *cmd]
    with log.open("wb") as out:
        return Processes(env).start(cmd, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)


def kill_leftovers(run: subprocess.Popen, token: str) -> None:
    if run.poll() is None:
        signal_group(run, signal.SIGKILL)
        run.wait()
    for pid in processes_with(token):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def with_ros2(env: dict[str, str]) -> dict[str, str]:
    exe = ros2()
    if exe is None:
        pytest.skip("no ros2 (ros2cli) installed here: the ros2 run case needs a real one")
    return {**env, "PATH": f"{Path(exe).parent}{os.pathsep}{env['PATH']}"}


#: steps of the run a test stops mid-run
MID_RUN_STEPS = 10000


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm", "sigint-ignored", "ros2-ctrl-c"])
def test_run_sh_stopped_mid_run_ends_every_node_and_keeps_both_bags(tmp_path, ros_env, how):
    token = uuid.uuid4().hex
    env = {**ros_env, TOKEN_VAR: token}
    if how.startswith("ros2"):
        env = with_ros2(env)  # skips, before anything is made, where ros2 is absent
    # Long enough that the stop, once a chunk is on disk (about 1 s in), lands mid-run on a
    # quick day too (3,000 steps took 2.3 s once).
    out = Outputs(tmp_path, _short(MID_RUN_STEPS))
    previous = old_bag(out.bag(""))
    log = tmp_path / "run.log"
    run = start_run_sh([str(out.scenario)], env, log, ignore_sigint=how == "sigint-ignored")
    recording = out.bag("new")
    try:
        # Mid-run: the plant is stepping and the recorder has flushed chunks.
        deadline = time.monotonic() + 300  # run.sh sets up the venv first
        on_disk = 0
        while on_disk < 500:
            assert run.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
            on_disk = max([messages_on_disk(m) for m in recording.glob("*.mcap")], default=0)
        assert "peers matched" in log.read_text()
        if how.startswith("ros2"):
            assert "starting nodes with: ros2 run uw_arm" in log.read_text()
        signalled = time.monotonic()
        if how == "sigterm":
            run.send_signal(signal.SIGTERM)
        elif how == "sigint-ignored":
            run.send_signal(signal.SIGINT)  # kill -INT to the job's pid
        else:  # the terminal sends SIGINT to the whole foreground group
            signal_group(run, signal.SIGINT)
        rc = run.wait(timeout=90)
        took = time.monotonic() - signalled
        left = processes_with(token)
        text = log.read_text()

        assert rc == (143 if how == "sigterm" else 130), text
        assert left == {}, f"left running after run.sh ended: {left}\n{text}"
        assert took < STOP_S, f"run.sh took {took:.1f} s to stop\n{text}"
        assert "every node stopped; no further run starts" in text
        assert "Traceback" not in text, text
        # No further run started, the earlier good bag is as it was.
        assert "/ baseline" not in text, text
        assert not out.bag("new", "baseline").exists()
        assert not out.bag("", "baseline").exists()
        assert digest(out.bag("")) == previous
        assert not recording.exists()
        bag = out.bag("interrupted")
        assert f"the interrupted run's bag: {bag.relative_to(REPO)}" in text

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
        # run.sh's log (every node's lines) says what each node saw if this fails.
        assert max(counts.values()) - min(counts.values()) <= 2, (counts, text[-6000:])
        assert_bag_is_reference(bag, reference("adaptive_robust", min(counts.values()) - 1))
        if "FATAL" in text or "KeyboardInterrupt" in text:
            pytest.xfail("a node logged a FATAL KeyboardInterrupt on SIGINT: the nodes' clean "
                         "end is issue 11.4's node-side fix (graph/runtime.py), not run.sh's")
    finally:
        kill_leftovers(run, token)
        out.remove()


def _short(steps: int, extra: str = "") -> str:
    text = PARAMS.read_text().replace("    steps: 3000 ", f"    steps: {steps} ")
    assert f"steps: {steps}" in text
    return text.replace("plant:\n  ros__parameters:\n",
                        f"plant:\n  ros__parameters:\n{extra}", 1)


def start_scenario(out: Outputs, ros_env: dict[str, str], tmp_path: Path
                   ) -> tuple[subprocess.Popen, str, Path]:
    """run.sh on ``out``'s scenario, its processes marked by a token; (run, token, log)."""
    token = uuid.uuid4().hex
    log = tmp_path / "run.log"
    return start_run_sh([str(out.scenario)], {**ros_env, TOKEN_VAR: token}, log), token, log


def test_a_completed_rerun_replaces_the_bags_and_figures_and_keeps_the_old(tmp_path, ros_env):
    out = Outputs(tmp_path, _short(200))
    previous = old_bag(out.bag(""))
    out.figures().mkdir(parents=True)
    (out.figures() / "old.png").write_bytes(b"old")
    run, token, log = start_scenario(out, ros_env, tmp_path)
    try:
        rc = run.wait(timeout=400)
        text = log.read_text()
        assert rc == 0, text
        assert processes_with(token) == {}
        for mode in ("adaptive_robust", "baseline"):
            assert topic_counts(out.bag("", mode)) == dict.fromkeys(topics.GRAPH_TOPICS, 201)
        assert digest(out.bag("previous")) == previous
        assert f"kept as {out.bag('previous').relative_to(REPO)}" in text
        assert (out.figures() / "fig3_tracking_error.png").is_file()
        assert (out.figures("previous") / "old.png").read_bytes() == b"old"
        figures = out.figures().relative_to(REPO)
        assert f"kept as {out.figures('previous').relative_to(REPO)}/" in text
        assert f"{figures}/fig3_tracking_error.png" in text  # where it stays, not .new
        assert not out.bag("new").exists() and not out.figures("new").exists()
        assert f"{out.figures('new').relative_to(REPO)}/" not in text
        assert "adaptive_robust    201" in text, text
        # the adaptive_robust run's animation beside its figures: one frame per 0.05 s
        from PIL import Image
        with Image.open(out.figures() / "animation.gif") as gif:
            assert gif.n_frames == 5  # t = 0, 0.05, .., 0.2 s
        assert f"wrote {figures}/animation.gif" in text
    finally:
        kill_leftovers(run, token)
        out.remove()


def test_viz_starts_the_viz_node_whose_markers_are_recorded(tmp_path, ros_env):
    out = Outputs(tmp_path, _short(1500))
    token = uuid.uuid4().hex
    log = tmp_path / "run.log"
    run = start_run_sh(["--viz", str(out.scenario)], {**ros_env, TOKEN_VAR: token}, log)
    try:
        rc = run.wait(timeout=400)
        text = log.read_text()
        assert rc == 0, text
        assert processes_with(token) == {}
        for mode in ("adaptive_robust", "baseline"):
            counts = {t["name"]: t["count"] for t in
                      bagio.bag_info(out.bag("", mode))["topics"]}
            assert counts.get(topics.VIZ_MARKERS, 0) > 0, counts
            assert {t: counts[t] for t in topics.GRAPH_TOPICS} == \
                dict.fromkeys(topics.GRAPH_TOPICS, 1501)
    finally:
        kill_leftovers(run, token)
        out.remove()


def test_a_run_under_a_namespace_keeps_its_bags_and_figures_under_its_name(tmp_path, ros_env):
    out = Outputs(tmp_path, _short(200))
    token, log = uuid.uuid4().hex, tmp_path / "run.log"
    run = start_run_sh(["--namespace", "port", str(out.scenario)],
                       {**ros_env, TOKEN_VAR: token}, log)
    try:
        rc = run.wait(timeout=400)
        text = log.read_text()
        assert rc == 0, text
        assert "[port.plant]" in text  # the node's name: /port/plant
        for mode in ("adaptive_robust", "baseline"):
            bag = out.bags / "port" / mode
            # named as at the root: every tool reads it as any bag
            assert topic_counts(bag) == dict.fromkeys(topics.GRAPH_TOPICS, 201), text
            # the run's settings reached the namespaced nodes (the mode, the readers)
            assert_bag_is_reference(bag, reference(mode, 200, out.scenario))
        assert (out.figures() / "port" / "fig3_tracking_error.png").is_file()
        assert out.leftovers() == [str(p.relative_to(REPO)) for p in (out.bags, out.figures())]
    finally:
        kill_leftovers(run, token)
        out.remove()


def test_a_run_made_to_diverge_is_a_failure_with_its_step_and_reason(tmp_path, ros_env):
    # The plant calls a joint speed beyond max_joint_speed divergence: 0.05 rad/s is
    # passed within the first steps of the paper case.
    out = Outputs(tmp_path, _short(3000, "    max_joint_speed: 0.05\n"))
    previous = old_bag(out.bag(""))
    run, token, log = start_scenario(out, ros_env, tmp_path)
    try:
        rc = run.wait(timeout=400)
        text = log.read_text()
        assert rc == 1, text
        assert processes_with(token) == {}
        assert "Traceback" not in text
        for mode in ("adaptive_robust", "baseline"):
            line = next(x for x in text.splitlines()
                        if x.startswith(f"[run] FAILED: {out.name} / {mode} stopped: "))
            assert "diverged in the step from" in line and "exit status 4" in line, line
            bag = out.bag("failed", mode)
            steps = topic_counts(bag)[topics.JOINT_STATES]
            assert 1 <= steps < 3001
            row = next(x for x in text.splitlines() if x.startswith(f"{mode} "))
            assert f"stopped at step {steps - 1}" in row, row
        # The earlier good bag stays; the failed attempt's figures are apart.
        assert digest(out.bag("")) == previous
        assert (out.figures("failed") / "fig3_tracking_error.png").is_file()
        assert not out.figures().exists()
    finally:
        kill_leftovers(run, token)
        out.remove()


def test_a_run_whose_bag_lost_messages_is_a_failure_naming_the_topics(tmp_path, ros_env):
    """Every node exits 0, but the recorder took no /ocean/current message after the
    150th (a fault made on purpose: recorder.DROP_VARIABLE, as a writer lost on the way
    leaves a bag): run.sh exits 1 naming the topic and its counts, keeps the bag as
    .failed, the table says "incomplete" for its errors, and uwarm plot refuses the bag."""
    out = Outputs(tmp_path, _short(300))
    previous = old_bag(out.bag(""))
    env = {**ros_env, "UWARM_MODES": "adaptive_robust",
           recorder_module.DROP_VARIABLE: f"{topics.OCEAN_CURRENT}:150"}
    run, token, log = start_scenario(out, env, tmp_path)
    try:
        rc = run.wait(timeout=400)
        text = log.read_text()
        assert rc == 1, text
        assert processes_with(token) == {}
        assert "Traceback" not in text
        line = next(x for x in text.splitlines()
                    if x.startswith(f"[run] FAILED: {out.name} / adaptive_robust: "))
        assert f"its bag is incomplete: {topics.OCEAN_CURRENT} 150 of 301 messages" in line, \
            line
        bag = out.bag("failed")
        assert topic_counts(bag)[topics.OCEAN_CURRENT] == 150
        assert topic_counts(bag)[topics.JOINT_STATES] == 301
        row = next(x for x in text.splitlines() if x.startswith("adaptive_robust "))
        assert row.split()[1:4] == ["301", "incomplete", "-"], row
        plotted = subprocess.run([sys.executable, "-m", "uw_arm_sim.cli", "plot", str(bag),
                                  "--out", str(tmp_path / "fig")], capture_output=True,
                                 text=True, env=ros_env)
        assert plotted.returncode == 1 and "150 of 301" in plotted.stderr, plotted.stderr
        assert integrity.check_bag(bag).incomplete is not None
        assert digest(out.bag("")) == previous  # the earlier good bag stays
        assert (out.figures("failed") / "fig3_tracking_error.png").is_file()
        assert not out.figures().exists()
    finally:
        kill_leftovers(run, token)
        out.remove()


BAD_INPUT = {
    "unknown scenario": (["paper_cas"], "no scenario 'paper_cas'"),
    "extra arguments": (["paper_case", "baseline"], "one SCENARIO at most"),
    "unknown option": (["--bogus"], "unknown option --bogus"),
    "bad namespace": (["--namespace", "/9lives"], "--namespace /9lives: not a ROS namespace"),
    "bad parameter": (["{bad_param}"], "m1 must be positive, got -3.0"),
    "bad arm file": (["{bad_arm}"], "links[0]"),
    "breaking wave": (["{breaking}"], "wave_amplitude 3.0 breaks"),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUT))
def test_bad_input_is_one_line_and_status_2_before_any_node_starts(tmp_path, ros_env, case):
    name = f"test_run_sh_{uuid.uuid4().hex[:8]}"
    files = {
        "bad_param": PARAMS.read_text().replace("    m1: 8.0", "    m1: -3.0"),
        "bad_arm": "/**:\n  ros__parameters:\n    arm_description: {arm}\n",
        "breaking": PARAMS.read_text().replace("wave_amplitude: 0.5", "wave_amplitude: 3.0"),
    }
    arm = tmp_path / "arm.yaml"
    arm.write_text("links:\n- mass: -1.0\n")
    paths = {}
    for key, text in files.items():
        paths[key] = tmp_path / f"{name}_{key}.yaml"
        paths[key].write_text(text.format(arm=arm))
    args, expected = BAD_INPUT[case]
    args = [a.format(**paths) for a in args]
    token = uuid.uuid4().hex
    result = subprocess.run(["bash", str(REPO / "run.sh"), *args], capture_output=True,
                            text=True, env={**ros_env, TOKEN_VAR: token}, timeout=300,
                            stdin=subprocess.DEVNULL)
    errors = [x for x in result.stderr.splitlines() if not x.startswith("[setup]")]
    assert result.returncode == 2, result.stderr
    assert len(errors) == 1 and errors[0].startswith("run.sh: "), result.stderr
    assert expected in errors[0], errors[0]
    assert "Traceback" not in result.stderr + result.stdout
    assert "[run]" not in result.stderr  # no node was started
    assert processes_with(token) == {}
    assert not list((REPO / "bags").glob(f"{name}*"))
    assert not list((REPO / "figures").glob(f"{name}*"))


def test_help_prints_usage():
    result = subprocess.run(["bash", str(REPO / "run.sh"), "--help"], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("./run.sh [--namespace NAME] [--viz] [SCENARIO]")
    assert "exit status 2" in result.stdout and "--help" in result.stdout
    assert "[setup]" not in result.stderr  # answered before anything is set up


def test_one_ctrl_c_reaching_the_recorder_twice_does_not_cut_its_drain(tmp_path, context,
                                                                       monkeypatch):
    """A Ctrl-C that reaches the recorder twice (its group, and a wrapper that passes it on)
    is one stop."""
    from rclpy.parameter import Parameter

    from uw_arm_sim.bag import recorder as recorder_module

    node = recorder_module.Recorder(
        context=context, parameter_overrides=[Parameter("bag_path", value=str(tmp_path / "b"))])
    clock = iter([100.0, 100.0 + recorder_module.SAME_STOP_S / 2,
                  100.0 + 2 * recorder_module.SAME_STOP_S])
    monkeypatch.setattr(recorder_module.time, "monotonic", lambda: next(clock))
    try:
        node.request_stop()
        node.request_stop()  # the same keypress, passed on
        assert node.stop_requested and not node.abort_drain
        node.request_stop()  # a second keypress, later: cut the drain short
        assert node.abort_drain
    finally:
        monkeypatch.undo()
        node.close()
        node.destroy_node()
