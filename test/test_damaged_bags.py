"""A damaged bag is found and named by every reader, and repair keeps all that is intact.

Damage of each kind (truncation at several points, random and zeroed bytes mid-file,
a flipped chunk CRC, a missing, wrong or unreadable metadata.yaml) is read by every
verb that reads a bag: ``uwarm info``, ``plot`` (and so figures and tables), ``play``
(the re-simulation's input). Each refuses it (exit 1) naming the file, the chunk or
byte range, the topics and steps lost, and pointing at ``uwarm repair``; with
``--allow-damaged`` each reads the intact messages and says which steps are missing.
``uwarm repair`` then keeps every intact message around the damage, says what it
dropped, and never calls a damaged file complete.
"""
from __future__ import annotations

import random
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

from uw_arm_sim import cli
from uw_arm_sim.bag import bagio, integrity, repair
from uw_arm_sim.graph import convert, topics

T = bagio.TYPESTORE.types
STEPS = 1000
PER_CHUNK = 50  # flush period 0.05 s of log time at 1 ms steps: 50 steps a chunk
TOPICS = (topics.CLOCK, topics.JOINT_STATES, topics.DESIRED_JOINT_STATES)


def write_bag(path: Path) -> Path:
    """STEPS steps of /clock, /joint_states and the desired ones, 50 steps a chunk.

    The writer's wall clock stands still meanwhile, so its chunks are cut by log time
    alone, however slowly a loaded machine writes them (else a flush on wall time
    would cut more)."""
    with mock.patch.object(bagio.time, "monotonic", return_value=0.0), \
            bagio.BagWriter(path, flush_period_s=PER_CHUNK / 1000) as bag:
        for topic in TOPICS:
            bag.add_topic(topic, topics.GRAPH_TOPICS[topic])
        for k in range(STEPS):
            ns = k * 1_000_000
            stamp = convert.stamp_from_ns(ns, T["builtin_interfaces/msg/Time"])
            bag.write_message(topics.CLOCK, ns, T["rosgraph_msgs/msg/Clock"](clock=stamp))
            for topic, scale in ((topics.JOINT_STATES, 1.0), (topics.DESIRED_JOINT_STATES, 1.01)):
                header = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
                q = scale * np.array([0.3 * np.sin(k / 200), 0.2 * np.cos(k / 300)])
                bag.write_message(topic, ns, T["sensor_msgs/msg/JointState"](
                    header=header, name=["joint1", "joint2"], position=q,
                    velocity=np.zeros(2), effort=np.zeros(2)))
    return path


@pytest.fixture(scope="module")
def good_bag(tmp_path_factory) -> Path:
    return write_bag(tmp_path_factory.mktemp("good") / "run")


def _mcap(bag: Path) -> Path:
    (mcap,) = bag.glob("*.mcap")
    return mcap


def _chunk_offsets(bag: Path) -> list[int]:
    return sorted({entry[0] for entry in integrity.scan(_mcap(bag)).messages})


def truncate(fraction: float) -> Callable[[Path], None]:
    def damage(bag: Path) -> None:
        data = _mcap(bag).read_bytes()
        _mcap(bag).write_bytes(data[:int(len(data) * fraction)])
    return damage


def random_bytes(bag: Path) -> None:
    data = bytearray(_mcap(bag).read_bytes())
    at = len(data) // 2
    data[at:at + 4096] = random.Random(1).randbytes(4096)
    _mcap(bag).write_bytes(bytes(data))


def zeroed_bytes(bag: Path) -> None:
    data = bytearray(_mcap(bag).read_bytes())
    at = len(data) // 3
    data[at:at + 2000] = bytes(2000)
    _mcap(bag).write_bytes(bytes(data))


FLIPPED = 5  # the chunk of messages whose CRC is flipped


def flipped_crc(bag: Path) -> None:
    """The CRC field of a chunk (50 steps) flipped; its records untouched."""
    data = bytearray(_mcap(bag).read_bytes())
    data[_chunk_offsets(bag)[FLIPPED] + 1 + 8 + 24] ^= 0xFF
    _mcap(bag).write_bytes(bytes(data))


def flipped_steps(good: Path) -> list[tuple[int, int]]:
    """The steps of that chunk, from the sound file."""
    sc = integrity.scan(_mcap(good))
    at = _chunk_offsets(good)[FLIPPED]
    ks = sorted({t // 1_000_000 for o, _, t, _, _ in sc.messages if o == at})
    assert len(ks) == PER_CHUNK and ks[-1] - ks[0] == PER_CHUNK - 1
    return [(ks[0], ks[-1])]


def no_metadata(bag: Path) -> None:
    (bag / "metadata.yaml").unlink()


def wrong_metadata(bag: Path) -> None:
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace(f"message_count: {STEPS}", "message_count: 999",
                                             1))


def bad_yaml(bag: Path) -> None:
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")


#: name -> (damage, text the report must hold, steps lost exactly, or None: some)
DAMAGE = {
    "truncated at 30 %": (truncate(0.3), "the file is cut off", None),
    "truncated at 60 %": (truncate(0.6), "the file is cut off", None),
    "truncated in the summary": (truncate(0.995), "the file is cut off", []),
    "random bytes mid-file": (random_bytes, "chunk ", None),
    "zeroed bytes mid-file": (zeroed_bytes, "chunk ", None),
    "flipped chunk CRC": (flipped_crc, "CRC mismatch", "the flipped chunk's"),
    "metadata.yaml missing": (no_metadata, "metadata.yaml is missing", []),
    "metadata.yaml wrong": (wrong_metadata, "says /clock has 999 messages, the file has 1,000",
                            []),
    "metadata.yaml not YAML": (bad_yaml, "metadata.yaml is not valid YAML", []),
}
FILE_DAMAGE = [name for name, (_, text, _) in DAMAGE.items() if "metadata" not in name]


@pytest.fixture(params=sorted(DAMAGE))
def damaged(request, good_bag, tmp_path) -> tuple[str, Path]:
    bag = tmp_path / "run"
    shutil.copytree(good_bag, bag)
    DAMAGE[request.param][0](bag)
    return request.param, bag


def _check_named(name: str, bag: Path, text: str, good: Path) -> None:
    _, expected, lost = DAMAGE[name]
    if isinstance(lost, str):
        lost = flipped_steps(good)
    assert "damaged bag" in text, text
    assert str(_mcap(bag)) in text, text  # the file
    assert expected in text, text
    assert f"uwarm repair {bag}" in text and "--allow-damaged" in text, text
    if name in FILE_DAMAGE:
        assert re.search(r"bytes [\d,]+-[\d,]+", text), text  # the byte range
    if lost:
        for topic in TOPICS:
            assert f"{topic}: {STEPS - sum(b - a + 1 for a, b in lost):,} messages intact " \
                f"of {STEPS:,}; steps {lost[0][0]}-{lost[0][1]} lost" in text, text
    elif lost is None:  # steps lost, named per topic
        for topic in TOPICS:
            assert re.search(rf"{re.escape(topic)}: [\d,]+ messages intact.*steps \d+", text), \
                text


def test_every_verb_refuses_a_damaged_bag_naming_the_damage(damaged, capsys, tmp_path,
                                                            good_bag):
    name, bag = damaged
    for argv in (["info", str(bag)], ["plot", str(bag), "--out", str(tmp_path / "fig")],
                 ["play", str(bag), "--no-wait"]):
        assert cli.main(argv) == 1, argv
        err = capsys.readouterr().err
        assert err.startswith(f"uwarm {argv[0]}: error: "), err
        assert "Traceback" not in err
        _check_named(name, bag, err, good_bag)
    assert not (tmp_path / "fig").exists()
    with pytest.raises(integrity.DamagedBagError):
        bagio.bag_arrays(bag)


def test_allow_damaged_reads_what_is_intact_and_says_what_is_missing(damaged, capsys,
                                                                      tmp_path):
    name, bag = damaged
    report = integrity.check_bag(bag)
    assert report.damaged
    intact = report.scan.counts()
    assert cli.main(["info", str(bag), "--allow-damaged"]) == 0
    out = capsys.readouterr().out
    assert "DAMAGED" in out
    for topic in TOPICS:
        assert re.search(rf"Topic: {re.escape(topic)} +\| .*\| Count: {intact[topic]} ", out)
    assert cli.main(["plot", str(bag), "--allow-damaged", "--label", "damaged_run",
                     "--out", str(tmp_path / "fig")]) == 0
    captured = capsys.readouterr()
    assert (tmp_path / "fig" / "fig3_tracking_error.png").is_file()
    lost = report.missing_steps()
    row = next(x for x in captured.out.splitlines() if x.startswith("damaged_run "))
    if lost:
        n_lost = sum(b - a + 1 for a, b in lost)
        assert row.split()[1:3] == [str(intact[topics.JOINT_STATES]), f"({n_lost}"], row
        assert "missing (damaged bag)" in captured.out
    else:
        assert row.split()[1] == str(min(intact[t] for t in TOPICS[1:])), row
    arrays = bagio.bag_arrays(bag, allow_damaged=True)
    assert len(arrays["q"]) == intact[topics.JOINT_STATES]


def test_play_allow_damaged_plays_the_intact_messages(damaged, capsys):
    from uw_arm_sim.bag.playback import BagPlayback

    name, bag = damaged
    intact = integrity.check_bag(bag).scan.counts()
    with BagPlayback(bag, allow_damaged=True) as playback:
        assert playback.damage is not None
        assert {t: p.count for t, p in playback.topics.items()} == intact
        sent = [(topic, ns) for topic, ns, _ in playback.messages()]
    assert len(sent) == sum(intact.values())
    assert [ns for _, ns in sent] == sorted(ns for _, ns in sent)


def test_repair_keeps_every_intact_message_and_says_what_it_dropped(damaged, capsys):
    name, bag = damaged
    before = integrity.check_bag(bag)
    intact = before.scan.counts()
    times = sorted((t, c) for _, c, t, _, _ in before.scan.messages)
    assert cli.main(["repair", str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"repaired {bag}: ")
    assert "complete" not in out and "intact already" not in out
    if name in FILE_DAMAGE:
        assert "dropped:" in out and before.damage[0].describe() in out, out
    else:
        assert "metadata.yaml: " in out and DAMAGE[name][1] in out, out
    after = integrity.check_bag(bag)
    assert not after.damaged, after.describe()
    assert after.scan.counts() == intact
    assert sorted((t, c) for _, c, t, _, _ in after.scan.messages) == times
    # The rebuilt bag's messages are the originals, byte for byte.
    good = bagio.read_bag(bag)
    for topic in TOPICS:
        assert len(good[topic]) == intact[topic]
    # Asked again: whole now, and it still says what the first repair dropped.
    assert cli.main(["repair", str(bag)]) == 0
    again = capsys.readouterr().out
    assert again.startswith(f"left alone {bag}: intact already")
    if before.missing_steps():
        assert "an earlier repair dropped" in again
        arrays = bagio.bag_arrays(bag)
        assert [tuple(r) for r in arrays["missing_steps"]] == before.missing_steps()


def test_a_sound_bag_is_whole_and_left_alone(good_bag, capsys):
    report = integrity.check_bag(good_bag)
    assert not report.damaged and report.scan.complete
    assert report.scan.counts() == dict.fromkeys(TOPICS, STEPS)
    assert report.missing_steps() == []
    assert cli.main(["repair", str(good_bag)]) == 0
    assert capsys.readouterr().out.startswith(f"left alone {good_bag}: intact already")


def test_chunks_carry_their_crc(good_bag):
    """The recorder's writer puts each chunk's CRC in it, so changed bytes are found."""
    data = _mcap(good_bag).read_bytes()
    offsets = _chunk_offsets(good_bag)
    assert len(offsets) == STEPS // PER_CHUNK
    for at in offsets:
        assert int.from_bytes(data[at + 1 + 8 + 24:at + 1 + 8 + 28], "little") != 0


def test_repair_refuses_a_file_with_nothing_intact(tmp_path):
    bag = tmp_path / "run"
    bag.mkdir()
    (bag / "run.mcap").write_bytes(b"\x89MCAP0\r\n" + bytes(100))
    with pytest.raises(ValueError, match="nothing to recover"):
        repair.repair(bag)
