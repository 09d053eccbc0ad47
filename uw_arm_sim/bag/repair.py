"""``uwarm repair BAG``: make a bag whose writer was killed readable again.

A recorder killed without closing (SIGKILL, power loss) leaves a bag directory
with an ``.mcap`` that stops after its last flushed chunk (no summary, no
footer, maybe half a record) and no ``metadata.yaml``: rosbags, ``ros2 bag``
and Foxglove refuse it. :func:`repair` rebuilds it in place:

1. the ``.mcap`` is copied by the mcap tools' recovery (``pymcap-cli
   recover``: every record it can read, chunk by chunk, into a new, complete
   file with summary and index), and the copy replaces the original once it
   reads back;
2. ``metadata.yaml`` is written from the recovered file, as rosbags' writer
   (and so the recorder) writes it for a bag closed properly: rosbag2 format
   version 9, one topic entry per channel with its message count, offered QoS
   and type hash.

Only what was on disk can come back: with the recorder's default
``flush_period_s`` that is all but the last second (wall and sim time) of the
run. A topic that had no message before the cut has no channel in the
recovered file and so no entry in the rebuilt ``metadata.yaml``. ROS-free.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML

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


def _metadata_ok(bag: Path, mcap: Path) -> bool:
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return False
    try:
        info = YAML(typ="safe").load(meta.read_text())["rosbag2_bagfile_information"]
        return mcap.name in info["relative_file_paths"]
    except (KeyError, TypeError, ValueError, OSError):
        return False


def _pymcap_cli() -> list[str]:
    beside = Path(sys.executable).parent / "pymcap-cli"
    if beside.exists():
        return [str(beside)]
    found = shutil.which("pymcap-cli")
    if found is None:
        raise FileNotFoundError("pymcap-cli is not installed (pip install pymcap-cli)")
    return [found]


def recover_mcap(src: Path, dst: Path) -> None:
    """Copy every readable record of ``src`` into a complete MCAP file ``dst``.

    Chunks stay uncompressed, as the recorder writes them. Raises ValueError
    when nothing could be recovered.
    """
    cmd = [*_pymcap_cli(), "--quiet", "recover", str(src), "-o", str(dst),
           "--compression", "none", "--force"]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                            env={**os.environ, "NO_COLOR": "1", "COLUMNS": "100"})
    # Exit codes (pymcap-cli recover --help): 0 read cleanly, 3 recovered
    # with the cut-off tail lost, 1 nothing recoverable.
    if result.returncode not in (0, 3) or not mcap_is_complete(dst):
        dst.unlink(missing_ok=True)
        out = (result.stdout + result.stderr).strip()
        raise ValueError(f"{src}: nothing recoverable (pymcap-cli recover exit "
                         f"{result.returncode}){': ' + out[-500:] if out else ''}")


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


def write_metadata(bag: Path, mcap: Path) -> dict[str, Any]:
    """Write ``bag/metadata.yaml`` for ``mcap`` (atomically) and return it."""
    doc = bag_metadata(mcap)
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
    """Rebuild the bag at ``path`` (directory, or its .mcap) so readers open it.

    A bag whose .mcap is complete and whose metadata.yaml names it is left
    alone unless ``force``; one with a complete .mcap but no (or another)
    metadata.yaml only gets a new metadata.yaml. ``keep_original`` keeps a
    cut-off file as ``<name>.mcap.orig`` beside the repaired one.
    """
    bag, mcap = _bag_and_mcap(Path(path))
    complete = mcap_is_complete(mcap)
    original = None
    if complete and _metadata_ok(bag, mcap) and not force:
        reason = "complete already (summary, footer and metadata.yaml)"
        repaired = False
    else:
        if complete:
            reason = "metadata.yaml missing or not naming the file"
        else:
            reason = "the .mcap has no summary or footer (its writer did not close it)"
            tmp = bag / f".{mcap.stem}.recovered.mcap"
            recover_mcap(mcap, tmp)
            if keep_original:
                original = mcap.with_name(mcap.name + ORIGINAL_SUFFIX)
                mcap.replace(original)
            tmp.replace(mcap)
        write_metadata(bag, mcap)
        repaired = True
    with Reader(bag) as reader:  # as every reader of the directory will see it
        counts = {conn.topic: conn.msgcount for conn in reader.connections}
        total = reader.message_count
    return RepairResult(bag=bag, mcap=mcap, repaired=repaired, reason=reason,
                        message_count=total, topic_counts=counts, original=original)


def format_result(result: RepairResult) -> str:
    head = "repaired" if result.repaired else "left alone"
    lines = [f"{head} {result.bag}: {result.reason}",
             f"  {result.mcap.name}: {result.message_count} messages"]
    lines += [f"  {topic}: {n}" for topic, n in result.topic_counts.items()]
    if result.original is not None:
        lines.append(f"  original kept as {result.original.name}")
    return "\n".join(lines)
