"""uwarm repair: a bag cut off by a kill is made readable again, losing at most a flush period."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal
from rosbags.rosbag2 import Reader, ReaderError
from ruamel.yaml import YAML

from uw_arm_sim import cli
from uw_arm_sim.bag import bagio, repair
from uw_arm_sim.graph import convert, topics

REPO = Path(__file__).resolve().parents[1]
T = bagio.TYPESTORE.types
DT_NS = 1_000_000
PERIOD_S = 0.05  # flush period of the writers here: 50 steps of log time
PYMCAP = Path(sys.executable).parent / "pymcap-cli"

# Writes M steps of /clock and /joint_states (log time k ms), says so, then
# waits to be killed without closing the bag.
_CUT_WRITER = """
import sys, time
import numpy as np
from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
T = bagio.TYPESTORE.types
path, period, steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
bag = bagio.BagWriter(path, flush_period_s=period).open()
bag.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
bag.add_topic(topics.JOINT_STATES, topics.GRAPH_TOPICS[topics.JOINT_STATES])
for k in range(steps):
    ns = k * 1_000_000
    stamp = convert.stamp_from_ns(ns, T["builtin_interfaces/msg/Time"])
    bag.write_message(topics.CLOCK, ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
    joints = T["sensor_msgs/msg/JointState"](header=header, name=["joint1", "joint2"],
        position=np.array([0.001 * k, -0.001 * k]), velocity=np.zeros(2), effort=np.zeros(2))
    bag.write_message(topics.JOINT_STATES, ns, joints)
print("written", flush=True)
time.sleep(600)
"""


def killed_bag(path: Path, steps: int) -> Path:
    """A bag whose writer wrote ``steps`` steps and was SIGKILLed before closing."""
    env = dict(os.environ,
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    child = subprocess.Popen(
        [sys.executable, "-c", _CUT_WRITER, str(path), str(PERIOD_S), str(steps)],
        stdout=subprocess.PIPE, text=True, env=env,
    )
    try:
        assert child.stdout.readline().strip() == "written"
    finally:
        child.kill()
        child.wait(timeout=30)
    assert not (path / "metadata.yaml").exists()
    return path


def closed_bag(path: Path, steps: int) -> Path:
    """The same messages, closed properly."""
    with bagio.BagWriter(path, flush_period_s=PERIOD_S) as bag:
        bag.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
        for k in range(steps):
            stamp = convert.stamp_from_ns(k * DT_NS, T["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, k * DT_NS, T["rosgraph_msgs/msg/Clock"](clock=stamp))
    return path


def doctor(mcap: Path) -> dict:
    result = subprocess.run([str(PYMCAP), "doctor", "--format", "jsonl", str(mcap)],
                            capture_output=True, text=True, timeout=120)
    records = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    (summary,) = [r for r in records if r["type"] == "summary"]
    return {"returncode": result.returncode, **summary}


def clock_steps(bag: Path) -> np.ndarray:
    return np.array([t for t, _ in bagio.read_bag(bag)[topics.CLOCK]]) // DT_NS


@pytest.mark.process
def test_killed_bag_is_refused_then_repaired_losing_at_most_a_flush_period(tmp_path):
    steps = 1000
    bag = killed_bag(tmp_path / "run", steps)
    with pytest.raises((ReaderError, FileNotFoundError)):  # no metadata.yaml
        Reader(bag).open()
    with pytest.raises(Exception):  # noqa: B017 (the mcap readers' own errors)
        bagio.read_bag(bag / "run.mcap")

    result = repair.repair(bag)

    assert result.repaired and result.mcap == bag / "run.mcap"
    report = doctor(result.mcap)
    assert report["returncode"] == 0 and report["errors"] == 0 and report["warnings"] == 0
    # What came back is a gapless prefix of what was written, short of it by
    # at most one flush period of log time (a chunk spans less than that).
    for topic in (topics.CLOCK, topics.JOINT_STATES):
        got = [t // DT_NS for t, _ in bagio.read_bag(bag)[topic]]
        assert got == list(range(len(got))), topic
        assert steps - len(got) <= PERIOD_S * 1e9 / DT_NS, f"{topic}: lost {steps - len(got)}"
    joints = bagio.read_bag(bag)[topics.JOINT_STATES]
    assert_array_equal([m.position[0] for _, m in joints], 0.001 * np.arange(len(joints)))
    info = bagio.bag_info(bag)
    assert info["message_count"] == result.message_count == sum(result.topic_counts.values())
    last = result.topic_counts[topics.CLOCK] - 1
    assert info["start_ns"] == 0 and info["end_ns"] == last * DT_NS


def test_rebuilt_metadata_equals_what_the_writer_writes_on_close(tmp_path):
    """A complete .mcap whose metadata.yaml was lost gets back the very same metadata.yaml."""
    bag = closed_bag(tmp_path / "whole", 300)
    yaml = YAML(typ="safe")
    written = yaml.load((bag / "metadata.yaml").read_text())
    (bag / "metadata.yaml").unlink()

    result = repair.repair(bag)

    assert result.repaired and "metadata.yaml" in result.reason
    assert yaml.load((bag / "metadata.yaml").read_text()) == written
    assert written["rosbag2_bagfile_information"]["topics_with_message_count"][0][
        "topic_metadata"]["type_description_hash"].startswith("RIHS01_")


@pytest.mark.process
def test_repaired_metadata_matches_a_closed_bag_of_the_same_messages(tmp_path):
    """Field for field what rosbags' writer writes for the messages that came back."""
    bag = killed_bag(tmp_path / "cut", 400)
    repair.repair(bag)
    kept = clock_steps(bag)
    reference = closed_bag(tmp_path / "ref", len(kept))
    yaml = YAML(typ="safe")
    got = yaml.load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    want = yaml.load((reference / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert got.keys() == want.keys()
    clock_entry = next(e for e in got["topics_with_message_count"]
                       if e["topic_metadata"]["name"] == topics.CLOCK)
    assert clock_entry == want["topics_with_message_count"][0]
    for key in ("version", "storage_identifier", "duration", "starting_time", "ros_distro",
                "compression_format", "compression_mode"):
        assert got[key] == want[key], key
    assert got["relative_file_paths"] == ["cut.mcap"]


@pytest.mark.process
def test_file_cut_inside_a_chunk_keeps_the_chunks_before_it(tmp_path):
    whole = closed_bag(tmp_path / "whole", 1000)
    data = (whole / "whole.mcap").read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut.mcap").write_bytes(data[: int(len(data) * 0.6)])

    repair.repair(cut)

    kept = clock_steps(cut)
    assert_array_equal(kept, np.arange(len(kept)))
    # 60% of the file, less at most one chunk of PERIOD_S of log time.
    assert len(kept) >= 0.6 * 1000 - PERIOD_S * 1e9 / DT_NS - 10
    assert doctor(cut / "cut.mcap")["errors"] == 0


def test_whole_bag_is_left_alone(tmp_path):
    bag = closed_bag(tmp_path / "whole", 50)
    before = {p.name: p.stat().st_mtime_ns for p in bag.iterdir()}
    result = repair.repair(bag)
    assert not result.repaired and result.message_count == 50
    assert {p.name: p.stat().st_mtime_ns for p in bag.iterdir()} == before


@pytest.mark.process
def test_keep_original_and_the_bag_can_still_be_overwritten(tmp_path):
    bag = killed_bag(tmp_path / "run", 200)
    original = (bag / "run.mcap").read_bytes()
    result = repair.repair(bag / "run.mcap", keep_original=True)
    assert result.original == bag / "run.mcap.orig"
    assert result.original.read_bytes() == original
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap", "run.mcap.orig"]
    with bagio.BagWriter(bag, overwrite=True) as writer:  # a new recording into the same place
        writer.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap"]


@pytest.mark.process
def test_cli_repair_then_info(tmp_path, capsys):
    bag = killed_bag(tmp_path / "run", 300)
    assert cli.main(["repair", str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"repaired {bag}") and "/joint_states" in out
    assert cli.main(["info", str(bag)]) == 0
    assert "Topic: /clock" in capsys.readouterr().out


@pytest.mark.parametrize("content", [b"", b"\x89MCAP0\r\n", b"not an mcap file at all"])
def test_cli_repair_reports_what_cannot_be_repaired(tmp_path, capsys, content):
    bag = tmp_path / "junk"
    bag.mkdir()
    (bag / "junk.mcap").write_bytes(content)
    assert cli.main(["repair", str(bag)]) == 1
    assert "uwarm repair: error:" in capsys.readouterr().err
    assert sorted(p.name for p in bag.iterdir()) == ["junk.mcap"]


def test_cli_repair_needs_one_mcap(tmp_path, capsys):
    assert cli.main(["repair", str(tmp_path / "missing")]) == 1
    assert "no bag at" in capsys.readouterr().err
    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / "b.mcap").write_bytes(b"")
    assert cli.main(["repair", str(tmp_path)]) == 1
    assert "expected one .mcap file" in capsys.readouterr().err
