"""Writing and reading the graph's rosbag2 recordings (MCAP storage), ROS-free.

Only rosbags, mcap-compatible output and numpy: a bag written here plays with
``ros2 bag play`` and opens in Foxglove (ros2msg schemas, cdr encoding), and
the analysis tools read bags without a ROS installation.
"""

from __future__ import annotations

import shutil
import struct
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from ruamel.yaml import YAML

from uw_arm_sim.bag import integrity
from uw_arm_sim.graph import cdr, convert, qos_policy, topics
from uw_arm_sim.graph.qos_policy import QosPolicy

#: The message definitions the graph uses are those of ROS 2 Jazzy.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

# rmw's "infinite" duration, as ros2 bag record writes it into metadata.yaml.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)

#: What a bag directory may hold; overwrite removes nothing else. (``.orig``: the
#: cut-off file that ``uwarm repair --keep-original`` keeps beside the repaired one.)
_BAG_FILE_NAMES = ("metadata.yaml", "metadata.yaml.tmp")
_BAG_FILE_SUFFIXES = (".mcap", ".db3", ".zstd", ".orig")


def contract_qos(policy: QosPolicy = qos_policy.GRAPH) -> Qos:
    """The graph's QoS ``policy`` (uw_arm_sim.graph.qos_policy; the per-step topics' by
    default) as rosbags Qos, with rmw's infinite durations as ros2 bag record writes them."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=policy.depth,
        reliability=QosReliability.RELIABLE if policy.reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if policy.transient_local
        else QosDurability.VOLATILE,
        deadline=_INFINITE,
        lifespan=_INFINITE,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_INFINITE,
        avoid_ros_namespace_conventions=False,
    )


def offered_qos(topic: str) -> Qos:
    """What the graph offers on ``topic`` (qos_policy.offered) as rosbags Qos."""
    return contract_qos(qos_policy.offered(topic))


def _remove_bag_dir(path: Path) -> None:
    # A typo in --output must not wipe an unrelated directory: only a
    # directory holding nothing but bag files is removed.
    if not path.is_dir():
        raise FileExistsError(f"bag path {path} exists and is not a directory")
    foreign = [
        p.name
        for p in path.iterdir()
        if p.is_dir() or not (p.name in _BAG_FILE_NAMES or p.suffix in _BAG_FILE_SUFFIXES)
    ]
    if foreign:
        raise FileExistsError(
            f"bag path {path} holds non-bag entries {sorted(foreign)[:5]}; not removing it"
        )
    shutil.rmtree(path)


class BagWriter:
    """A rosbag2 (version 9, MCAP) directory writer for serialized messages.

    Use as a context manager. On leaving, also through an exception, the bag
    is closed properly (footer, summary, metadata.yaml), so what was written
    stays readable.

    The MCAP chunk is closed and the file flushed at least every
    ``flush_period_s`` of wall time (on write, or when :meth:`flush_if_due` is
    called) and before a message whose log time is ``flush_period_s`` or more
    past the first one of the open chunk. So a process killed without closing
    loses at most that much of the recording, counted in wall time and in log
    time alike (sim time in the graph's bags, which runs slower or faster than
    the wall clock); its ``.mcap`` is then recoverable (``uwarm repair``).
    rosbags itself closes a chunk only once it exceeds 1 MiB and offers no
    setting for that. A chunk is also closed once it holds ``chunk_bytes``
    (64 KiB, ~55 steps of the graph), so damage to the file (a chunk whose CRC
    no longer matches is lost whole) costs little.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        overwrite: bool = False,
        flush_period_s: float = 1.0,
        typestore: Typestore = TYPESTORE,
        chunk_bytes: int = 64 * 1024,
    ) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        self.flush_period_s = flush_period_s
        self.chunk_bytes = chunk_bytes
        self.typestore = typestore
        self.counts: dict[str, int] = {}
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._topics: dict[str, tuple[str, list[Qos]]] = {}
        self._last_flush = time.monotonic()
        self._period_ns = round(flush_period_s * 1e9)
        self._chunk_start_ns: int | None = None  # first log time in the open chunk

    def open(self) -> BagWriter:
        if self._writer is not None:
            raise RuntimeError(f"bag {self.path} is already open")
        if self.path.exists() or self.path.is_symlink():
            if not self.overwrite:
                raise FileExistsError(f"bag path {self.path} exists (pass overwrite=True)")
            _remove_bag_dir(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        _chunks_with_crc(self._writer.storage)
        self._last_flush = time.monotonic()
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def add_topic(self, topic: str, msgtype: str, qos: Qos | list[Qos] | None = None) -> None:
        """Register ``topic``; ``qos`` (default :func:`contract_qos`) is the offered QoS.

        Its channel is made at its first message, as ``ros2 bag record`` does: a
        channel with no message would make the MCAP statistics name a channel
        that readers never see (``pymcap-cli doctor``: STATISTICS_UNKNOWN_CHANNEL).
        """
        if self._writer is None:
            raise RuntimeError(f"bag {self.path} is not open")
        if topic in self.counts:
            raise ValueError(f"topic {topic} already added to bag {self.path}")
        profiles = [contract_qos()] if qos is None else [qos] if isinstance(qos, Qos) else qos
        self._topics[topic] = (msgtype, profiles)
        self.counts[topic] = 0

    def _connection(self, topic: str) -> Connection:
        if topic not in self._connections:
            assert self._writer is not None
            msgtype, profiles = self._topics[topic]
            self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self.typestore, offered_qos_profiles=profiles
            )
        return self._connections[topic]

    def write(self, topic: str, log_time_ns: int, cdr_bytes: bytes | memoryview) -> None:
        """Append one CDR-serialized message of a registered topic."""
        if self._writer is None:
            raise RuntimeError(f"bag {self.path} is not open")
        connection = self._connection(topic)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_time_ns
        elif abs(log_time_ns - self._chunk_start_ns) >= self._period_ns:
            self.flush()  # the chunk would span flush_period_s of log time
            self._chunk_start_ns = log_time_ns
        self._writer.write(connection, log_time_ns, cdr_bytes)
        self.counts[topic] += 1
        chunk = getattr(getattr(self._writer, "storage", None), "chunk", None)
        if chunk is not None and chunk.bio.tell() >= self.chunk_bytes:
            self.flush()
        else:
            self.flush_if_due()

    def write_message(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Serialize a typestore message object and append it."""
        data = self.typestore.serialize_cdr(msg, self._topics[topic][0])
        self.write(topic, log_time_ns, data)

    def flush_if_due(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_period_s:
            self.flush()

    def flush(self) -> None:
        """Close the pending MCAP chunk (if it holds messages) and flush the file."""
        self._last_flush = time.monotonic()
        self._chunk_start_ns = None
        storage: Any = self._writer.storage if self._writer else None
        # rosbags exposes no chunk-size or flush setting; these are McapWriter
        # internals (rosbags 0.11), hence the getattr guards.
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and chunk.msgs:
            storage.close_chunk()
        bio = getattr(storage, "bio", None)
        if bio is not None:
            bio.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        """One entry of metadata.yaml's custom_data, written at close."""
        if self._writer is None:
            raise RuntimeError(f"bag {self.path} is not open")
        self._writer.set_custom_data(key, value)

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml; idempotent."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()


def _chunks_with_crc(storage: Any) -> None:
    """Make rosbags' MCAP writer put each chunk's CRC in it (rosbags 0.11 writes 0, "no
    CRC"), so that readers find a chunk whose bytes changed (uw_arm_sim.bag.integrity).

    The CRC (of the chunk's uncompressed records) is written into the chunk header's
    uncompressed_crc field right after rosbags wrote the chunk.
    """
    close_chunk = getattr(storage, "close_chunk", None)
    if close_chunk is None or not hasattr(storage, "chunk") or not hasattr(storage, "bio"):
        return

    def close_chunk_with_crc() -> None:
        crc = zlib.crc32(storage.chunk.bio.getbuffer())
        start = storage.bio.tell()
        close_chunk()
        end = storage.bio.tell()
        storage.bio.seek(start + 1 + 8 + 24)  # opcode, length, start, end, size
        storage.bio.write(struct.pack("<I", crc))
        storage.bio.seek(end)

    storage.close_chunk = close_chunk_with_crc


#: the stamp of a CDR message that starts with a builtin_interfaces/Time
cdr_stamp_ns = cdr.stamp_ns


def read_bag(path: str | Path, allow_damaged: bool = False
             ) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a bag: topic -> [(log_time_ns, message)], in log-time order.

    ``path`` is a bag directory or a single .mcap file. Messages are rosbags
    dataclasses; types come from the bag's own definitions. A damaged bag
    (integrity.check_bag) raises integrity.DamagedBagError, naming the damage; with
    ``allow_damaged`` its intact messages are read.
    """
    report = integrity.require_intact(path, allow_damaged)
    return read_intact(report) if report.damaged else _read_all(path)


def _read_all(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, [])
        for conn, log_time, raw in reader.messages():
            out[conn.topic].append((log_time, reader.deserialize(raw, conn.msgtype)))
    return out


def read_intact(report: integrity.BagReport) -> dict[str, list[tuple[int, Any]]]:
    """The intact messages of a damaged bag, as :func:`read_bag` gives them."""
    assert report.scan is not None, f"{report.bag}: no .mcap to read"
    sc = report.scan
    out: dict[str, list[tuple[int, Any]]] = {c.topic: [] for c in sc.channels.values()}
    for channel, log_ns, raw in integrity.intact_messages(sc):
        schema = sc.schemas.get(channel.schema_id)
        if schema is None:
            continue
        out[channel.topic].append((log_ns, TYPESTORE.deserialize_cdr(raw, schema.name)))
    return out


def _joint_columns(msg: Any, field: str, n: int,
                   expected: list[str] | None = None) -> np.ndarray:
    # Order by name, so a publisher listing joints in another order still fits; the
    # names are the run's own (its first JointState's), joint1..jointn without any.
    values = np.asarray(getattr(msg, field), dtype=np.float64)
    expected = expected or list(topics.joint_names(n))
    if values.size != n:
        return np.full(n, np.nan)
    names = list(msg.name)
    if names and names != expected:
        if sorted(names) != sorted(expected):
            return np.full(n, np.nan)
        values = values[[names.index(j) for j in expected]]
    return values


def _joint_count(items: list[Any]) -> int:
    """How many joints a run's JointStates name (2 for a run without names)."""
    first = items[0] if items else None
    if first is not None and len(first.name):
        return len(first.name)
    return len(first.position) if first is not None and len(first.position) else \
        len(topics.JOINT_NAMES)


def _stack(rows: list[np.ndarray], topic: str) -> np.ndarray:
    try:
        return np.stack(rows)
    except ValueError as err:
        raise ValueError(f"{topic}: messages do not share one shape ({err})") from None


def bag_arrays(path: str | Path, allow_damaged: bool = False) -> dict[str, np.ndarray]:
    """The contract's signals of a recorded run as numpy arrays, row k = step k.

    Keys (each present when its topic is in the bag): ``t`` (s, /joint_states
    stamps), ``q``, ``dq``, ``effort`` (N+1, n); ``qd``, ``dqd`` (N+1, n) and
    ``t_desired``; ``joint_names`` (n,), the joints as the run's JointStates name them
    (their columns in that order); ``commands`` (N+1, n) from /arm/effort_commands; the
    controller's rows (``qd``, ``dqd``, ``t_desired``, ``commands``, ``estimates``) are its answers
    in order, row n answering the state at ``t_desired[n]`` (every step in lockstep);
    ``estimates``, ``actual`` (N+1, 5) in topics.ESTIMATE_LABELS order (the paper
    case), or (N+1, p) for a described arm, and ``estimate_names`` (p,), the names
    their layout's label gives; ``hydro_points``, ``current``, ``wave`` (N+1, P, 3);
    ``clock`` (s); ``arm_description``, a 0-d string array, the YAML text of
    /plant/arm_description (present for a described arm only:
    ``uw_arm_sim.model.arm_files.description_from_yaml`` reads it); ``robot_description``,
    a 0-d string array, the URDF of /robot_description.
    A run cut short may leave topics with different lengths.

    A damaged bag raises integrity.DamagedBagError unless ``allow_damaged``; then the
    intact steps are read, ``missing_steps`` (m, 2) holds the inclusive step ranges lost
    and ``damage`` the report's text. A bag whose recorder found it incomplete (messages
    lost on the way: a failed run) is read, ``incomplete`` (0-d) naming the topics short
    with their counts.
    """
    report = integrity.require_intact(path, allow_damaged)
    msgs = {topic: [m for _, m in items]
            for topic, items in (read_intact(report) if report.damaged
                                 else _read_all(path)).items()}
    out: dict[str, np.ndarray] = {}
    if report.damaged or report.repair_note:
        out["missing_steps"] = np.array(report.missing_steps(), dtype=np.int64).reshape(-1, 2)
        out["damage"] = np.array(report.describe() if report.damaged else
                                 f"{report.bag} was repaired; it lost:\n{report.repair_note}")
    if report.incomplete is not None:
        out["incomplete"] = np.array(report.incomplete_line())
    first_states = msgs.get(topics.JOINT_STATES) or msgs.get(topics.DESIRED_JOINT_STATES) or []
    n = _joint_count(first_states)
    joints = list(first_states[0].name) if first_states and len(first_states[0].name) else None
    if joints is not None:
        out["joint_names"] = np.array(joints)

    def states(topic: str, t_key: str, pos_key: str, vel_key: str) -> None:
        items = msgs.get(topic)
        if items is None:
            return
        out[t_key] = np.array([convert.ns_from_stamp(m.header.stamp) for m in items]) / 1e9
        out[pos_key] = _stack([_joint_columns(m, "position", n, joints) for m in items], topic)
        out[vel_key] = _stack([_joint_columns(m, "velocity", n, joints) for m in items], topic)

    states(topics.JOINT_STATES, "t", "q", "dq")
    if topics.JOINT_STATES in msgs:
        out["effort"] = _stack(
            [_joint_columns(m, "effort", n, joints) for m in msgs[topics.JOINT_STATES]],
            topics.JOINT_STATES)
    states(topics.DESIRED_JOINT_STATES, "t_desired", "qd", "dqd")
    if topics.CLOCK in msgs:
        clock_ns = np.array([convert.ns_from_stamp(m.clock) for m in msgs[topics.CLOCK]])
        out["clock"] = clock_ns / 1e9

    # The estimated parameters are those the layouts' labels name (a1..b2 if unnamed).
    labels = {topic: convert.vector_label(msgs[topic][0])
              for topic in (topics.ESTIMATES, topics.ACTUAL_PARAMETERS) if msgs.get(topic)}
    named = sorted({label for label in labels.values() if label})
    if len(named) > 1:
        raise ValueError(f"{topics.ESTIMATES} and {topics.ACTUAL_PARAMETERS} name different "
                         f"parameters: {named}")
    names = named[0].split(",") if named else list(topics.ESTIMATE_LABELS)
    if named:
        out["estimate_names"] = np.array(names)
    vectors = {
        "commands": (topics.EFFORT_COMMANDS, n),
        "estimates": (topics.ESTIMATES, len(names)),
        "actual": (topics.ACTUAL_PARAMETERS, len(names)),
    }
    for key, (topic, size) in vectors.items():
        if topic in msgs:
            rows = [convert.vector_from_multiarray(m, expected_len=size) for m in msgs[topic]]
            out[key] = _stack(rows, topic) if rows else np.empty((0, size))
    if msgs.get(topics.ARM_DESCRIPTION):
        out["arm_description"] = np.array(msgs[topics.ARM_DESCRIPTION][-1].data)
    if msgs.get(topics.ROBOT_DESCRIPTION):
        out["robot_description"] = np.array(msgs[topics.ROBOT_DESCRIPTION][-1].data)
    points = {
        "hydro_points": topics.HYDRO_POINTS,
        "current": topics.OCEAN_CURRENT,
        "wave": topics.OCEAN_WAVE_VELOCITY,
    }
    for key, topic in points.items():
        if topic in msgs:
            rows = [convert.points_from_multiarray(m) for m in msgs[topic]]
            out[key] = _stack(rows, topic) if rows else np.empty((0, 0, 3))
    return out


def _topic_row(conn: Connection) -> dict[str, Any]:
    ext = conn.ext
    assert isinstance(ext, ConnectionExtRosbag2), f"{conn.topic}: not a rosbag2 connection"
    return {
        "name": conn.topic,
        "type": conn.msgtype,
        "count": conn.msgcount,
        "serialization_format": ext.serialization_format,
        "offered_qos_profiles": [
            {
                "history": q.history.name.lower(),
                "depth": q.depth,
                "reliability": q.reliability.name.lower(),
                "durability": q.durability.name.lower(),
            }
            for q in ext.offered_qos_profiles
        ],
    }


def bag_info(path: str | Path, allow_damaged: bool = False) -> dict[str, Any]:
    """What ``ros2 bag info`` reports, as a dict (times in ns of the bag's clock).

    A damaged bag raises integrity.DamagedBagError; with ``allow_damaged`` the dict
    describes the intact messages and ``damage`` holds the report's text. For an
    incomplete recording (integrity.BagReport.incomplete) ``incomplete`` names the topics
    short, with their counts; ``held_of_published`` is the recorder's count at close,
    topic -> (held, published), where it left one.
    """
    path = Path(path)
    report = integrity.require_intact(path, allow_damaged)
    info = _damaged_info(path, report) if report.damaged else _sound_info(path)
    info["held_of_published"] = report.held_of_published
    if report.incomplete is not None:
        info["incomplete"] = report.incomplete_line()
    return info


def _sound_info(path: Path) -> dict[str, Any]:
    meta = {}
    if (path / "metadata.yaml").is_file():
        doc = YAML(typ="safe").load((path / "metadata.yaml").read_text())
        meta = doc["rosbag2_bagfile_information"]
    files = [path / f for f in meta.get("relative_file_paths", [])] if meta else [path]
    with Reader(path) as reader:
        count = reader.message_count
        start = reader.start_time if count else 0
        # rosbags' end_time is one past the last message.
        end = reader.end_time - 1 if count else 0
        topic_rows = [_topic_row(conn) for conn in reader.connections]
    return {
        "path": str(path),
        "files": [f.name for f in files],
        "size_bytes": sum(f.stat().st_size for f in files if f.exists()),
        "storage_identifier": meta.get("storage_identifier", path.suffix.lstrip(".")),
        "version": meta.get("version"),
        "ros_distro": meta.get("ros_distro"),
        "start_ns": start,
        "end_ns": end,
        "duration_ns": end - start,
        "message_count": count,
        "topics": topic_rows,
    }


def _damaged_info(path: Path, report: integrity.BagReport) -> dict[str, Any]:
    sc = report.scan
    meta, _ = integrity.read_metadata(report.bag) if path.is_dir() else (None, [])
    meta = meta or {}
    rows, times = [], []
    if sc is not None:
        counts = sc.counts()
        times = [t for _, _, t, _, _ in sc.messages]
        for channel in sc.channels.values():
            schema = sc.schemas.get(channel.schema_id)
            rows.append({"name": channel.topic, "type": schema.name if schema else "?",
                         "count": counts.get(channel.topic, 0),
                         "serialization_format": channel.message_encoding,
                         "offered_qos_profiles": []})
    start, end = (min(times), max(times)) if times else (0, 0)
    return {
        "path": str(path),
        "files": [report.mcap.name] if report.mcap else [],
        "size_bytes": report.mcap.stat().st_size if report.mcap else 0,
        "storage_identifier": "mcap",
        "version": meta.get("version"),
        "ros_distro": meta.get("ros_distro"),
        "start_ns": start,
        "end_ns": end,
        "duration_ns": end - start,
        "message_count": len(times),
        "topics": rows,
        "damage": report.describe(),
    }


def _size(n: float) -> str:
    if n < 1024:
        return f"{n} B"
    for unit in ("KiB", "MiB", "GiB"):
        n /= 1024
        if n < 1024 or unit == "GiB":
            break
    return f"{n:.1f} {unit}"


def format_bag_info(info: dict[str, Any]) -> str:
    """``ros2 bag info``-style text of :func:`bag_info`'s dict."""

    def secs(ns: int) -> str:
        return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d} s"

    lines = [
        f"Files:             {', '.join(info['files'])}",
        f"Bag size:          {_size(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}",
        f"ROS Distro:        {info['ros_distro']}",
        f"Duration:          {secs(info['duration_ns'])}",
        f"Start:             {secs(info['start_ns'])}",
        f"End:               {secs(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
    ]
    width = max((len(t["name"]) for t in info["topics"]), default=0)
    twidth = max((len(t["type"]) for t in info["topics"]), default=0)
    for i, t in enumerate(info["topics"]):
        head = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{head}Topic: {t['name']:<{width}} | Type: {t['type']:<{twidth}} | "
            f"Count: {t['count']} | Serialization Format: {t['serialization_format']}"
        )
    if not info["topics"]:
        lines.append("Topic information:")
    if info.get("held_of_published"):  # the recorder's count at close
        lines.append("Held/published:    " + ", ".join(
            f"{t} {held}/{published}" for t, (held, published)
            in info["held_of_published"].items()))
    if info.get("incomplete"):
        lines.append(f"INCOMPLETE: {info['incomplete']}")
    if info.get("damage"):
        lines.append("DAMAGED (the counts above are the intact messages only):")
        lines += [f"  {line}" for line in info["damage"].splitlines()]
    return "\n".join(lines)
