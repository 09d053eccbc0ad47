"""Bags: BagWriter output read back by rosbags, mcap and pymcap-cli; convert; figures; cli."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from numpy.testing import assert_array_equal
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from uw_arm_sim import cli
from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment import figures
from uw_arm_sim.graph import convert, topics

TS = bagio.TYPESTORE
T = TS.types
STEPS = 20  # k = 0 .. STEPS
REPO = Path(__file__).resolve().parents[1]


def joint_state(k: int, q: np.ndarray, dq: np.ndarray, effort: np.ndarray):
    header = T["std_msgs/msg/Header"](
        stamp=convert.stamp_from_ns(k * 1_000_000, T["builtin_interfaces/msg/Time"]),
        frame_id="",
    )
    return T["sensor_msgs/msg/JointState"](
        header=header, name=list(topics.JOINT_NAMES), position=q, velocity=dq, effort=effort
    )


def synthetic_run(steps: int = STEPS) -> dict[str, np.ndarray]:
    """Arrays shaped like bag_arrays' output, with distinct values per step."""
    k = np.arange(steps + 1, dtype=np.float64)
    t = k * 1_000_000 / 1e9  # as the nodes compute it from the stamps
    q = np.stack((np.sin(t), 0.5 * t), -1)
    return {
        "t": t,
        "q": q,
        "dq": np.stack((np.cos(t), 0.5 + 0 * t), -1),
        "effort": np.stack((k, -k), -1),
        "qd": q + 1e-3 * np.stack((t, -t), -1),
        "dqd": np.stack((t, t), -1),
        "commands": np.stack((k + 1, -k - 1), -1),
        "estimates": 2.0 + np.outer(t, np.arange(1.0, 6.0)),
        "actual": 3.0 - np.outer(t, np.arange(1.0, 6.0)),
        "hydro_points": np.stack([np.arange(6.0).reshape(2, 3) + s for s in k]),
        "current": np.tile([[0.5, 0.0, 0.0]], (steps + 1, 2, 1)),
        "wave": np.stack([np.full((2, 3), 0.01 * s) for s in k]),
    }


def write_run(path: Path, run: dict[str, np.ndarray], **kwargs) -> None:
    f64 = T["std_msgs/msg/Float64MultiArray"]
    time_cls = T["builtin_interfaces/msg/Time"]
    vectors = {
        topics.EFFORT_COMMANDS: ("commands", convert.EFFORT_LABEL),
        topics.ESTIMATES: ("estimates", convert.ESTIMATES_LABEL),
        topics.ACTUAL_PARAMETERS: ("actual", convert.ESTIMATES_LABEL),
    }
    points = {
        topics.HYDRO_POINTS: "hydro_points",
        topics.OCEAN_CURRENT: "current",
        topics.OCEAN_WAVE_VELOCITY: "wave",
    }
    with bagio.BagWriter(path, **kwargs) as bag:
        for topic, msgtype in topics.GRAPH_TOPICS.items():
            bag.add_topic(topic, msgtype)
        for k in range(len(run["t"])):
            ns = k * 1_000_000
            clock = T["rosgraph_msgs/msg/Clock"](clock=convert.stamp_from_ns(ns, time_cls))
            bag.write_message(topics.CLOCK, ns, clock)
            bag.write_message(
                topics.JOINT_STATES,
                ns,
                joint_state(k, run["q"][k], run["dq"][k], run["effort"][k]),
            )
            desired = joint_state(k, run["qd"][k], run["dqd"][k], np.zeros(0))
            bag.write_message(topics.DESIRED_JOINT_STATES, ns, desired)
            for topic, (key, label) in vectors.items():
                bag.write_message(
                    topic, ns, convert.multiarray_from_vector(run[key][k], label, f64)
                )
            for topic, key in points.items():
                bag.write_message(topic, ns, convert.multiarray_from_points(run[key][k], f64))


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory) -> tuple[Path, dict[str, np.ndarray]]:
    path = tmp_path_factory.mktemp("bags") / "run"
    run = synthetic_run()
    write_run(path, run)
    return path, run


def mcap_file(bag: Path) -> Path:
    (path,) = bag.glob("*.mcap")
    return path


# --- BagWriter output ------------------------------------------------------------------------


def test_bag_directory_has_metadata_and_one_mcap(run_bag):
    bag, _ = run_bag
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run.mcap"]


def test_read_bag_gives_every_message_in_step_order(run_bag):
    bag, _ = run_bag
    messages = bagio.read_bag(bag)
    assert set(messages) == set(topics.GRAPH_TOPICS)
    for topic, items in messages.items():
        assert [log_time for log_time, _ in items] == [k * 1_000_000 for k in range(STEPS + 1)], (
            topic
        )
    stamps = [convert.ns_from_stamp(m.clock) for _, m in messages[topics.CLOCK]]
    assert stamps == [k * 1_000_000 for k in range(STEPS + 1)]


def test_bag_arrays_round_trip_the_run(run_bag):
    bag, run = run_bag
    arrays = bagio.bag_arrays(bag)
    for key, expected in run.items():
        assert_array_equal(arrays[key], expected, err_msg=key)
    assert_array_equal(arrays["clock"], run["t"])
    assert_array_equal(arrays["t_desired"], run["t"])


def test_mcap_reader_sees_ros2msg_schemas_and_cdr(run_bag):
    bag, _ = run_bag
    with mcap_file(bag).open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.name for s in summary.schemas.values()} == set(topics.GRAPH_TOPICS.values())
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.topic for c in summary.channels.values()} == set(topics.GRAPH_TOPICS)
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert summary.statistics.message_count == len(topics.GRAPH_TOPICS) * (STEPS + 1)
        count = 0
        for schema, _, message in reader.iter_messages(topics=[topics.JOINT_STATES]):
            assert schema.name == "sensor_msgs/msg/JointState"
            assert "float64[] position" in schema.data.decode()
            assert message.log_time == count * 1_000_000
            count += 1
        assert count == STEPS + 1


def test_bag_messages_deserialize_with_rclpy(run_bag):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    bag, run = run_bag
    with mcap_file(bag).open("rb") as f:
        _, _, message = next(make_reader(f).iter_messages(topics=[topics.JOINT_STATES]))
    msg = deserialize_message(message.data, JointState)
    assert list(msg.name) == list(topics.JOINT_NAMES)
    assert_array_equal(msg.position, run["q"][0])


@pytest.mark.process
def test_pymcap_cli_doctor_finds_no_errors_or_warnings(run_bag):
    bag, _ = run_bag
    exe = Path(sys.executable).parent / "pymcap-cli"
    assert exe.exists(), f"{exe} missing: install pymcap-cli beside the test interpreter"
    result = subprocess.run(
        [str(exe), "doctor", "--format", "jsonl", str(mcap_file(bag))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines() if line.startswith("{")]
    (summary,) = [r for r in records if r["type"] == "summary"]
    bad = [r for r in records if r.get("severity") in ("error", "warning")]
    assert summary["errors"] == 0 and summary["warnings"] == 0, bad
    assert summary["complete"] and summary["messages"] == len(topics.GRAPH_TOPICS) * (STEPS + 1)


def test_metadata_records_the_contract_qos(run_bag):
    bag, _ = run_bag
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    for entry in meta["topics_with_message_count"]:
        (qos,) = entry["topic_metadata"]["offered_qos_profiles"]
        assert qos["reliability"] == "reliable"
        latched = entry["topic_metadata"]["name"] in topics.LATCHED_TOPICS
        assert qos["durability"] == ("transient_local" if latched else "volatile")
        assert qos["history"] == "keep_last"
        assert qos["depth"] == (1 if latched else topics.QOS_DEPTH)
        assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")


def test_bag_info_counts_and_times(run_bag):
    bag, _ = run_bag
    info = bagio.bag_info(bag)
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == len(topics.GRAPH_TOPICS) * (STEPS + 1)
    assert (info["start_ns"], info["end_ns"]) == (0, STEPS * 1_000_000)
    assert info["duration_ns"] == STEPS * 1_000_000
    by_name = {t["name"]: t for t in info["topics"]}
    assert by_name[topics.JOINT_STATES]["type"] == "sensor_msgs/msg/JointState"
    assert {t["count"] for t in info["topics"]} == {STEPS + 1}
    assert {t["serialization_format"] for t in info["topics"]} == {"cdr"}
    text = bagio.format_bag_info(info)
    assert "Storage id:        mcap" in text
    assert f"Messages:          {info['message_count']}" in text
    assert "Duration:          0.020000000 s" in text
    assert text.count("Topic: ") == len(topics.GRAPH_TOPICS)


def test_existing_bag_is_replaced_only_when_asked(tmp_path):
    path = tmp_path / "bag"
    write_run(path, synthetic_run(2))
    with pytest.raises(FileExistsError, match=str(path)):
        bagio.BagWriter(path).open()
    write_run(path, synthetic_run(4), overwrite=True)
    assert len(bagio.read_bag(path)[topics.CLOCK]) == 5


def test_overwrite_refuses_a_directory_that_is_not_a_bag(tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="non-bag"):
        bagio.BagWriter(tmp_path, overwrite=True).open()
    assert (tmp_path / "notes.txt").exists()


def test_bag_is_closed_properly_when_the_block_raises(tmp_path):
    path = tmp_path / "bag"
    clock = T["rosgraph_msgs/msg/Clock"](clock=T["builtin_interfaces/msg/Time"](sec=1, nanosec=2))
    with pytest.raises(RuntimeError, match="boom"), bagio.BagWriter(path) as bag:
        bag.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
        bag.write_message(topics.CLOCK, 1_000_000_002, clock)
        raise RuntimeError("boom")
    assert [t for t, _ in bagio.read_bag(path)[topics.CLOCK]] == [1_000_000_002]


_KILLED_WRITER = """
import sys, time
from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import convert, topics
T = bagio.TYPESTORE.types
Clock, Time = T["rosgraph_msgs/msg/Clock"], T["builtin_interfaces/msg/Time"]
bag = bagio.BagWriter(sys.argv[1], flush_period_s=float(sys.argv[2])).open()
bag.add_topic(topics.CLOCK, topics.GRAPH_TOPICS[topics.CLOCK])
n = 0
while True:
    ns = time.monotonic_ns()
    bag.write_message(topics.CLOCK, ns, Clock(clock=convert.stamp_from_ns(ns, Time)))
    n += 1
    if n % 200 == 0:
        print(n, flush=True)
    time.sleep(0.0002)
"""


@pytest.mark.process
def test_sigkilled_writer_loses_at_most_the_flush_period(tmp_path):
    period = 0.2
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    child = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(tmp_path / "bag"), str(period)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        start = time.monotonic()
        # Let it write through several flush periods (its output paces this loop).
        while time.monotonic() - start < 5 * period:
            assert child.stdout.readline(), "writer died"
        killed_at = time.monotonic_ns()
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait(timeout=10)
    log_times = []
    with (tmp_path / "bag" / "bag.mcap").open("rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Message):
                    log_times.append(record.log_time)
        except EndOfFile:  # the cut-off tail: no footer, maybe half a record
            pass
    assert log_times, "nothing recoverable"
    lost_s = (killed_at - max(log_times)) * 1e-9
    # Without the timed flush nothing at all would be on disk: rosbags flushes per 1 MiB.
    assert lost_s < period + 0.5, f"lost the last {lost_s:.3f} s"


def test_cdr_stamp_ns_reads_clock_and_joint_state_as_rclpy_writes_them():
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    stamp = Time(sec=12, nanosec=345_678_901)
    js = JointState(name=["joint1"], position=[1.0])
    js.header.stamp = stamp
    assert bagio.cdr_stamp_ns(serialize_message(Clock(clock=stamp))) == 12_345_678_901
    assert bagio.cdr_stamp_ns(serialize_message(js)) == 12_345_678_901
    big_endian = (
        bytes([0, 0, 0, 0]) + (-2).to_bytes(4, "big", signed=True) + (7).to_bytes(4, "big")
    )
    assert bagio.cdr_stamp_ns(big_endian) == -2 * 1_000_000_000 + 7
    with pytest.raises(ValueError, match="too short"):
        bagio.cdr_stamp_ns(b"\x00\x01\x00\x00")


def test_msg_defs_are_the_jazzy_definitions():
    store = get_typestore(Stores.EMPTY)
    names = {
        "Clock": "rosgraph_msgs/msg/Clock",
        "Time": "builtin_interfaces/msg/Time",
        "Header": "std_msgs/msg/Header",
        "JointState": "sensor_msgs/msg/JointState",
        "Float64MultiArray": "std_msgs/msg/Float64MultiArray",
        "MultiArrayLayout": "std_msgs/msg/MultiArrayLayout",
        "MultiArrayDimension": "std_msgs/msg/MultiArrayDimension",
        "String": "std_msgs/msg/String",
    }
    assert sorted(p.stem for p in (REPO / "msg_defs").glob("*.msg")) == sorted(names)
    for stem, msgtype in names.items():
        text = (REPO / "msg_defs" / f"{stem}.msg").read_text()
        store.register(get_types_from_msg(text, msgtype))
    for msgtype in names.values():
        assert store.hash_rihs01(msgtype) == TS.hash_rihs01(msgtype), msgtype


# --- convert ---------------------------------------------------------------------------------


def message_classes():
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Float64MultiArray

    return [
        pytest.param(Float64MultiArray, Time, id="rclpy"),
        pytest.param(
            T["std_msgs/msg/Float64MultiArray"], T["builtin_interfaces/msg/Time"], id="rosbags"
        ),
    ]


@pytest.mark.parametrize(("f64", "time_cls"), message_classes())
def test_convert_round_trips(f64, time_cls):
    points = np.array([[0.25, 0.0, -5.0], [0.6, 0.1, -5.0]])
    msg = convert.multiarray_from_points(points, f64)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [
        ("point", 2, 6),
        ("axis", 3, 3),
    ]
    assert_array_equal(convert.points_from_multiarray(msg), points)
    empty = convert.multiarray_from_points(np.zeros((0, 3)), f64)
    assert convert.points_from_multiarray(empty).shape == (0, 3)

    vec = np.array([2.189, 0.267, 0.5, 0.0, 0.0])
    msg = convert.multiarray_from_vector(vec, convert.ESTIMATES_LABEL, f64)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("a1,a2,a3,b1,b2", 5, 5)]
    assert_array_equal(convert.vector_from_multiarray(msg, 5, convert.ESTIMATES_LABEL), vec)

    for ns in (0, 1, 999_999_999, 1_000_000_000, 3_000_000_001, -1):
        stamp = convert.stamp_from_ns(ns, time_cls)
        assert 0 <= stamp.nanosec < 1_000_000_000
        assert convert.ns_from_stamp(stamp) == ns


def test_convert_messages_survive_cdr_between_rclpy_and_rosbags():
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray

    points = np.arange(6.0).reshape(2, 3)
    raw = serialize_message(convert.multiarray_from_points(points, Float64MultiArray))
    back = TS.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray")
    assert_array_equal(convert.points_from_multiarray(back), points)
    msg = convert.multiarray_from_vector([1.0, 2.0], convert.EFFORT_LABEL, back.__class__)
    raw = bytes(TS.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray"))
    back = deserialize_message(raw, Float64MultiArray)
    assert_array_equal(convert.vector_from_multiarray(back, 2, convert.EFFORT_LABEL), [1.0, 2.0])


def test_vector_without_dims_is_a_plain_vector():
    from std_msgs.msg import Float64MultiArray

    assert_array_equal(convert.vector_from_multiarray(Float64MultiArray(data=[1.0, 2.0])), [1, 2])


def _f64(dims, data, offset=0):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=la, size=s, stride=st) for la, s, st in dims],
        data_offset=offset,
    )
    return Float64MultiArray(layout=layout, data=[float(x) for x in data])


POINTS_OK = [("point", 2, 6), ("axis", 3, 3)]


@pytest.mark.parametrize(
    ("dims", "n_data", "offset", "match"),
    [
        ([("point", 2, 6)], 6, 0, "needs 2 dims"),
        ([*POINTS_OK, ("x", 1, 1)], 6, 0, "needs 2 dims"),
        ([("axis", 3, 3), ("point", 2, 6)], 6, 0, "labels"),
        ([("point", 2, 6), ("xyz", 3, 3)], 6, 0, "labels"),
        ([("point", 3, 6), ("axis", 2, 2)], 6, 0, "'axis' dim"),
        ([("point", 2, 5), ("axis", 3, 3)], 6, 0, "stride must be 3"),
        (POINTS_OK, 5, 0, "layout describes 6 values, data has 5"),
        (POINTS_OK, 7, 0, "layout describes 6 values, data has 7"),
        (POINTS_OK, 6, 1, "data_offset"),
    ],
)
def test_points_layout_errors(dims, n_data, offset, match):
    with pytest.raises(ValueError, match=match):
        convert.points_from_multiarray(_f64(dims, range(n_data), offset))


@pytest.mark.parametrize(
    ("dims", "n_data", "kwargs", "match"),
    [
        ([("a", 1, 2), ("b", 2, 2)], 2, {}, "needs 1 dim"),
        ([("a1,a2", 2, 4)], 2, {}, "stride 4 != size 2"),
        ([("a1,a2", 2, 2)], 3, {}, "layout describes 2 values, data has 3"),
        ([("a1,a2", 2, 2)], 2, {"expected_len": 5}, "must have 5 entries"),
        ([], 3, {"expected_len": 2}, "must have 2 entries"),
        ([("joint1,joint2", 2, 2)], 2, {"label": convert.ESTIMATES_LABEL}, "label must be"),
    ],
)
def test_vector_layout_errors(dims, n_data, kwargs, match):
    with pytest.raises(ValueError, match=match):
        convert.vector_from_multiarray(_f64(dims, range(n_data)), **kwargs)


def test_writers_reject_bad_shapes():
    from std_msgs.msg import Float64MultiArray

    with pytest.raises(ValueError, match=r"\(P, 3\)"):
        convert.multiarray_from_points(np.zeros((2, 2)), Float64MultiArray)
    with pytest.raises(ValueError, match="names 2 entries"):
        convert.multiarray_from_vector(np.zeros(3), "a,b", Float64MultiArray)
    with pytest.raises(ValueError, match="1-D"):
        convert.multiarray_from_vector(np.zeros((1, 2)), "a,b", Float64MultiArray)


# --- figures and the cli ---------------------------------------------------------------------


def test_figures_and_summary_from_bags(run_bag, tmp_path):
    bag, run = run_bag
    written = figures.figures({"adaptive_robust": bag, "baseline": bag}, tmp_path / "figs")
    names = [
        "fig3_tracking_error.png",
        "fig4_a1.png",
        "fig5_a2.png",
        "fig6_a3.png",
        "fig7_b1.png",
        "fig8_b2.png",
    ]
    assert [p.name for p in written] == names
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    _, err = figures.tracking_error(bagio.bag_arrays(bag))
    table = figures.summary_table({"adaptive_robust": bag})
    lines = table.splitlines()
    assert lines[0].split() == [
        "run",
        "steps",
        "rms",
        "err",
        "(mm)",
        "max",
        "err",
        "(mm)",
        *topics.ESTIMATE_LABELS,
    ]
    cells = lines[2].split()
    assert cells[:2] == ["adaptive_robust", str(STEPS + 1)]
    assert float(cells[2]) == pytest.approx(1e3 * np.sqrt(np.mean(err**2)), abs=1e-3)
    assert float(cells[3]) == pytest.approx(1e3 * err.max(), abs=1e-3)
    assert [float(c) for c in cells[4:]] == pytest.approx(run["estimates"][-1], abs=1e-4)


def test_cli_info_and_plot(run_bag, tmp_path, capsys):
    bag, _ = run_bag
    assert cli.main(["info", str(bag)]) == 0
    assert "Topic: /joint_states" in capsys.readouterr().out
    out = tmp_path / "figs"
    assert cli.main(["plot", str(bag), str(bag), "--label", "a", "b", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "fig8_b2.png" in printed and printed.splitlines()[-1].startswith("b ")
    assert len(list(out.glob("*.png"))) == 6


def test_cli_reports_errors_without_a_traceback(run_bag, tmp_path, capsys):
    bag, _ = run_bag
    assert cli.main(["info", str(tmp_path / "missing")]) == 1
    assert "uwarm info: error:" in capsys.readouterr().err
    assert cli.main(["plot", str(bag), "--label", "a", "b"]) == 1
    assert "2 --label given for 1 bags" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["record"])  # --output is required
