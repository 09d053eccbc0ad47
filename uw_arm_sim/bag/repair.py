"""``uwarm repair BAG``: keep every intact message of a damaged or cut-off bag, readably.

A recorder killed without closing (SIGKILL, power loss) leaves a bag directory with
an ``.mcap`` that stops after its last flushed chunk (no summary, no footer, maybe
half a record) and no ``metadata.yaml``; a disk or a copy may damage bytes anywhere
in the file. :func:`repair` rebuilds such a bag in place:

1. the file is scanned record by record (uw_arm_sim.bag.integrity: framing, every
   chunk's CRC, resynchronizing after damage on the next sound chunk), and every
   intact message, with its channel and schema, is written into a new, complete MCAP
   file (uncompressed chunks, summary and index, CRCs), which replaces the original
   once it reads back whole;
2. ``metadata.yaml`` is written from the rebuilt file, as rosbags' writer (and so the
   recorder) writes it for a bag closed properly: rosbag2 format version 9, one topic
   entry per channel with its message count, offered QoS and type hash.

What was dropped (each damaged chunk or byte range, and per topic the steps lost) is
reported. Only what was on disk and intact can come back: with the recorder's default
``flush_period_s``, a kill loses the last second of the run; a damaged chunk loses its
own stretch of time (one flush period). A topic that had no intact message has no
channel in the rebuilt file and so no entry in its ``metadata.yaml``. ROS-free.
"""

from __future__ import annotations

from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

from uw_arm_sim.bag import integrity
from uw_arm_sim.bag.bagio import TYPESTORE

#: What rosbags' writer (so the recorder) puts as ros_distro in metadata.yaml.
ROS_DISTRO = "rosbags"
ORIGINAL_SUFFIX = ".orig"


@dataclass(frozen=True)
class RepairResult:
    bag: Path  #: the bag directory
    mcap: Path  #: its (now complete) .mcap file
    repaired: bool  #: False: it was complete already and nothing was changed
    reason: str  #: why it needed repair, or why not
    message_count: int
    topic_counts: dict[str, int]
    original: Path | None = None  #: the cut-off file, when kept
    dropped: tuple[str, ...] = ()  #: what was damaged and left out


def _bag_and_mcap(path: Path) -> tuple[Path, Path]:
    """(bag directory, its .mcap) for a bag directory or a .mcap file in one."""
    if path.is_file():
        if path.suffix != ".mcap":
            raise ValueError(f"{path} is not an .mcap file or a bag directory")
        return path.parent, path
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}")
    files = sorted(p for p in path.glob("*.mcap") if not p.name.startswith("."))
    if len(files) != 1:
        found = ", ".join(p.name for p in files) or "none"
        raise ValueError(f"{path}: expected one .mcap file, found {found}; name the file")
    return path, files[0]


def mcap_is_complete(mcap: Path) -> bool:
    """True when the file ends with a summary and footer that the mcap reader accepts."""
    try:
        with mcap.open("rb") as stream:
            return make_reader(stream).get_summary() is not None
    except (McapError, OSError, ValueError, EOFError):
        return False


def rebuild_mcap(sc: integrity.Scan, dst: Path) -> int:
    """Write every intact message of the scanned file (whose channel and schema are known)
    into a complete MCAP file ``dst``; returns how many. ValueError if there are none."""
    count = 0
    with dst.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.NONE, chunk_size=1 << 18,
                        index_types=IndexType.CHUNK | IndexType.MESSAGE)
        writer.start(profile="ros2", library="uwarm repair")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for channel, log_ns, raw in integrity.intact_messages(sc):
            schema = sc.schemas.get(channel.schema_id)
            if schema is None:
                continue
            if schema.id not in schema_ids:
                schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                               schema.data)
            if channel.id not in channel_ids:
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_ids[schema.id],
                    channel.metadata)
            writer.add_message(channel_ids[channel.id], log_ns, raw, log_ns)
            count += 1
        writer.finish()
    if count == 0:
        dst.unlink(missing_ok=True)
        raise ValueError(f"{sc.path}: no intact message with a known channel and schema; "
                         "nothing to recover")
    return count


def recover_mcap(src: Path, dst: Path) -> None:
    """Copy every intact message of ``src`` into a complete MCAP file ``dst``."""
    rebuild_mcap(integrity.scan(src), dst)


def _type_hash(msgtype: str) -> str:
    # RIHS01 of the Jazzy definition, as the recorder's metadata.yaml gives it.
    try:
        return TYPESTORE.hash_rihs01(msgtype)
    except KeyError:
        return ""


def bag_metadata(mcap: Path) -> dict[str, Any]:
    """The ``metadata.yaml`` document (rosbag2 version 9) of a complete .mcap file."""
    with Reader(mcap) as reader:
        count = reader.message_count
        start = reader.start_time if count else 0
        duration = max(0, reader.end_time - 1 - start) if count else 0  # end_time: last + 1
        topics = []
        for conn in reader.connections:
            ext = conn.ext
            if not isinstance(ext, ConnectionExtRosbag2):
                raise ValueError(f"{mcap}: channel {conn.topic} is not a rosbag2 channel")
            topics.append({
                "topic_metadata": {
                    "name": conn.topic,
                    "type": conn.msgtype,
                    "serialization_format": ext.serialization_format,
                    "offered_qos_profiles": dump_qos_v9(ext.offered_qos_profiles),
                    "type_description_hash": conn.digest or _type_hash(conn.msgtype),
                },
                "message_count": conn.msgcount,
            })
    return {
        "rosbag2_bagfile_information": {
            "version": 9,
            "storage_identifier": "mcap",
            "relative_file_paths": [mcap.name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "files": [{
                "path": mcap.name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }],
            "custom_data": None,
            "ros_distro": ROS_DISTRO,
        }
    }


#: metadata.yaml custom_data key under which repair notes what it dropped.
REPAIR_NOTE = integrity.REPAIR_NOTE


def write_metadata(bag: Path, mcap: Path, note: str | None = None,
                   steps: list[tuple[int, int]] | None = None) -> dict[str, Any]:
    """Write ``bag/metadata.yaml`` for ``mcap`` (atomically) and return it; ``note`` (what
    a repair dropped) and ``steps`` (the step ranges lost) go into its custom_data, so
    readers still say what is missing."""
    doc = bag_metadata(mcap)
    if note:
        doc["rosbag2_bagfile_information"]["custom_data"] = {
            REPAIR_NOTE: note, integrity.REPAIR_STEPS: integrity.format_steps(steps or [])}
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(doc, text)
    tmp = bag / "metadata.yaml.tmp"
    tmp.write_text(text.getvalue(), "utf8")
    tmp.replace(bag / "metadata.yaml")
    return doc


def repair(path: str | Path, *, keep_original: bool = False, force: bool = False
           ) -> RepairResult:
    """Rebuild the bag at ``path`` (directory, or its .mcap) so readers open it whole.

    A bag that integrity.check_bag finds sound is left alone unless ``force`` (then
    its metadata.yaml is rewritten); one with a sound .mcap but a missing or wrong
    metadata.yaml only gets a new metadata.yaml; a damaged .mcap is rebuilt from its
    intact messages (``keep_original``: the damaged file is kept as
    ``<name>.mcap.orig``). The result says what was wrong and what was dropped.
    """
    bag, mcap = _bag_and_mcap(Path(path))
    report = integrity.check_bag(bag if Path(path).is_dir() else mcap)
    original = None
    dropped: list[str] = []
    if not report.damaged and not force:
        reason = "intact already (every record and chunk CRC checks out, metadata.yaml " \
            "matches the file)"
        if report.repair_note:
            reason += "; an earlier repair dropped:\n    " + \
                report.repair_note.replace("\n", "\n    ")
        repaired = False
    else:
        if report.file_damaged:
            assert report.scan is not None
            reason = f"{mcap.name} is damaged"
            dropped = [d.describe() for d in report.damage]
            dropped += [f"lost: {loss.describe()}" for loss in report.losses
                        if loss.missing_steps or loss.after_step is not None
                        or (loss.expected is not None and loss.expected != loss.found)]
            unknown = sum(1 for _, cid, _, _, _ in report.scan.messages
                          if cid not in report.scan.channels)
            if unknown:
                dropped.append(f"{unknown} intact messages of channels whose definition was "
                               "lost")
            tmp = bag / f".{mcap.stem}.recovered.mcap"
            rebuild_mcap(report.scan, tmp)
            if keep_original:
                original = mcap.with_name(mcap.name + ORIGINAL_SUFFIX)
                mcap.replace(original)
            tmp.replace(mcap)
        elif report.metadata_problems:
            reason = "metadata.yaml: " + "; ".join(report.metadata_problems)
        else:
            reason = "rewritten on request (--force); the bag was intact"
        if dropped:
            write_metadata(bag, mcap, "\n".join(dropped), report.missing_steps())
        else:
            write_metadata(bag, mcap, report.repair_note, report.repaired_steps)
        repaired = True
    after = integrity.check_bag(bag)
    if after.damaged:
        raise ValueError(f"{bag}: still damaged after repair:\n{after.describe()}")
    with Reader(bag) as reader:  # as every reader of the directory will see it
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
        total = reader.message_count
    return RepairResult(bag=bag, mcap=mcap, repaired=repaired, reason=reason,
                        message_count=total, topic_counts=counts, original=original,
                        dropped=tuple(dropped))


def format_result(result: RepairResult) -> str:
    head = "repaired" if result.repaired else "left alone"
    lines = [f"{head} {result.bag}: {result.reason}"]
    if result.dropped:
        lines.append("  dropped:")
        lines += [f"    {line}" for line in result.dropped]
    kept = "kept" if result.dropped else "in the bag"
    lines.append(f"  {result.mcap.name}: {result.message_count} messages {kept}")
    lines += [f"  {topic}: {n}" for topic, n in result.topic_counts.items()]
    if result.original is not None:
        lines.append(f"  original kept as {result.original.name}")
    return "\n".join(lines)
