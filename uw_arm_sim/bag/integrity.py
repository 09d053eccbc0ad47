"""Is a bag whole? Every record of its MCAP walked, every CRC checked, damage named. ROS-free.

:func:`scan` reads an ``.mcap`` record by record (the MCAP spec's framing: opcode,
uint64 length, content), checks each chunk's CRC of its records and that they parse,
the data section's and the summary's CRCs when the writer set them, the header and
footer magic, and resynchronizes after damage on the next chunk whose framing and CRC
hold, so that everything intact around the damage anywhere in the file is found.
:func:`check_bag` adds the bag directory's ``metadata.yaml`` (present, naming the file,
counts that match) and gives a :class:`BagReport`: which file, which byte ranges or
chunks are damaged and why, which topics and steps are lost. Readers refuse a damaged
bag with :class:`DamagedBagError` (its text suggests ``uwarm repair``) unless told to go
on, and then read the intact messages that :func:`intact_messages` yields.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from uw_arm_sim.graph import topics

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_DATA_END = 7, 8, 0x0B, 0x0F
_MAX_OP = 0x0F
_U8, _U16, _U32, _U64 = struct.Struct("<B"), struct.Struct("<H"), struct.Struct("<I"), \
    struct.Struct("<Q")
_RECORD = struct.Struct("<BQ")
_CHUNK_HEAD = struct.Struct("<QQQI")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_FOOTER = struct.Struct("<QQI")

#: metadata.yaml custom_data key of what ``uwarm repair`` dropped.
REPAIR_NOTE = "uwarm_repair_dropped"
#: ... and of the step ranges it lost, "a-b,c-d" (inclusive)
REPAIR_STEPS = "uwarm_repair_missing_steps"

#: metadata.yaml custom_data keys of the recorder's verdict at close: "complete" or
#: "incomplete: <topics and counts>"; per graph topic "held/published"; the messages the
#: middleware reported lost; the plant's timing it judged by
VERDICT = "uwarm_recorder_verdict"
HELD = "uwarm_recorder_held_of_published"
LOST = "uwarm_recorder_lost"
TIMING = "uwarm_recorder_timing"
#: messages a graph topic may lack against the longest (the step a stop cut off, a
#: controller's command whose desired state did not follow) and still be whole
SHORT_SLACK = 2
#: The graph topics each node publishes together, one of each per step or answer
#: (CONTRACT.md, Lockstep order): one of a group short of the others lost messages on the
#: way, in either timing.
PUBLISHED_TOGETHER = (
    (topics.CLOCK, topics.JOINT_STATES, topics.HYDRO_POINTS, topics.ACTUAL_PARAMETERS),
    (topics.EFFORT_COMMANDS, topics.ESTIMATES, topics.DESIRED_JOINT_STATES),
    (topics.OCEAN_CURRENT, topics.OCEAN_WAVE_VELOCITY),
)

#: The hint every damage message ends with.
REPAIR_HINT = "run `uwarm repair {bag}` to keep every intact message in a readable copy, " \
    "or pass --allow-damaged to read what is intact"


class DamagedBagError(ValueError):
    """A bag whose file or metadata is damaged; ``report`` says what and where."""

    def __init__(self, report: BagReport) -> None:
        super().__init__(report.describe())
        self.report = report


@dataclass(frozen=True)
class Damage:
    """One damaged stretch of the file: bytes [start, end), what was wrong."""

    start: int
    end: int
    what: str
    chunk: int | None = None  #: index of the chunk in file order, if it was one
    log_range_ns: tuple[int, int] | None = None  #: the chunk's header's log times, if read

    def describe(self) -> str:
        where = f"bytes {self.start:,}-{self.end:,}"
        if self.chunk is not None:
            where = f"chunk {self.chunk} ({where})"
        return f"{where}: {self.what}"


@dataclass
class Channel:
    id: int
    topic: str
    message_encoding: str
    schema_id: int
    metadata: dict[str, str]


@dataclass
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Scan:
    """What :func:`scan` found in one .mcap file."""

    path: Path
    size: int
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    #: (offset of the chunk or message record, channel id, log time ns, data offset, length)
    messages: list[tuple[int, int, int, int, int]] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    chunks: int = 0  #: chunks found (intact or not)
    complete: bool = False  #: summary and footer present and sound
    #: channel id -> message count the summary's statistics give (if the summary is sound)
    summary_counts: dict[int, int] | None = None
    summary_range_ns: tuple[int, int] | None = None
    #: (log start, log end) of each chunk the summary indexes
    summary_chunks: list[tuple[int, int, int]] = field(default_factory=list)
    #: record offset -> records of an intact compressed chunk (its messages' bytes)
    compressed: dict[int, bytes] = field(default_factory=dict)

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

    def counts(self) -> dict[str, int]:
        """topic -> intact messages found."""
        out = {c.topic: 0 for c in self.channels.values()}
        for _, cid, _, _, _ in self.messages:
            topic = self.channels[cid].topic if cid in self.channels else f"<channel {cid}>"
            out[topic] = out.get(topic, 0) + 1
        return out


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("string runs past its record")
    return bytes(buf[pos + 4:end]).decode("utf8"), end


def _bytes_field(buf: bytes | memoryview, pos: int) -> tuple[bytes, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("bytes run past their record")
    return bytes(buf[pos + 4:end]), end


def _map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("map runs past its record")
    out, p = {}, pos + 4
    while p < end:
        key, p = _string(buf, p)
        value, p = _string(buf, p)
        out[key] = value
    if p != end:
        raise ValueError("map length does not match its entries")
    return out, end


def _schema(body: bytes | memoryview) -> Schema:
    (sid,) = _U16.unpack_from(body, 0)
    name, p = _string(body, 2)
    encoding, p = _string(body, p)
    data, p = _bytes_field(body, p)
    return Schema(sid, name, encoding, data)


def _channel(body: bytes | memoryview) -> Channel:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, p = _string(body, 4)
    encoding, p = _string(body, p)
    meta, p = _map(body, p)
    return Channel(cid, topic, encoding, sid, meta)


def _definition(out: Scan, op: int, body: bytes | memoryview) -> bool:
    """Keep a Schema or Channel record (the first of an id wins); False for other ops."""
    if op == OP_SCHEMA:
        schema = _schema(body)
        out.schemas.setdefault(schema.id, schema)
    elif op == OP_CHANNEL:
        channel = _channel(body)
        out.channels.setdefault(channel.id, channel)
    else:
        return False
    return True


def _decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(bytes(data), max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.decompress(bytes(data)))
    raise ValueError(f"unknown chunk compression {compression!r}")


@dataclass
class _Chunk:
    start_ns: int
    end_ns: int
    records: bytes
    records_offset: int  #: where the records start in the file (uncompressed chunks only)


def _parse_chunk(body: memoryview, offset: int) -> _Chunk:
    """The chunk record whose content starts at file ``offset``; ValueError if unsound."""
    start_ns, end_ns, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, p = _string(body, _CHUNK_HEAD.size)
    (n,) = _U64.unpack_from(body, p)
    p += 8
    if p + n != len(body):
        raise ValueError("its records' length does not fit the chunk")
    records = _decompress(compression, body[p:], size)
    if len(records) != size:
        raise ValueError(f"its records are {len(records)} bytes, the header says {size}")
    if crc and zlib.crc32(records) != crc:
        raise ValueError("CRC mismatch (its records are not what was written)")
    return _Chunk(start_ns, end_ns, records, offset + p if compression == "" else -1)


def _chunk_records(chunk: _Chunk) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, content, content offset within the records) of a chunk; ValueError if they
    do not parse."""
    buf = memoryview(chunk.records)
    pos = 0
    while pos < len(buf):
        if pos + _RECORD.size > len(buf):
            raise ValueError("a record is cut off at the chunk's end")
        op, n = _RECORD.unpack_from(buf, pos)
        start = pos + _RECORD.size
        if not 1 <= op <= _MAX_OP or start + n > len(buf):
            raise ValueError(f"a record at offset {pos} in the chunk does not parse")
        yield op, buf[start:start + n], start
        pos = start + n


def _plausible_chunk(data: memoryview, pos: int) -> bool:
    """Does a sound chunk record start at ``pos``? (framing, lengths, CRC)"""
    if pos + _RECORD.size + _CHUNK_HEAD.size + 12 > len(data) or data[pos] != OP_CHUNK:
        return False
    (n,) = _U64.unpack_from(data, pos + 1)
    body_at = pos + _RECORD.size
    if body_at + n > len(data) or n < _CHUNK_HEAD.size + 12:
        return False
    try:
        _parse_chunk(data[body_at:body_at + n], body_at)
    except (ValueError, struct.error, UnicodeDecodeError):
        return False
    return True


def _tail_summary(raw: bytes) -> int | None:
    """Where the summary starts, as the footer at the file's end says (None: no footer)."""
    at = len(raw) - len(MAGIC) - _RECORD.size - _FOOTER.size
    if at < len(MAGIC) or raw[-len(MAGIC):] != MAGIC or raw[at] != OP_FOOTER:
        return None
    summary_start = _U64.unpack_from(raw, at + _RECORD.size)[0]
    return summary_start if len(MAGIC) < summary_start < at else None


def _resync(data: memoryview, pos: int, raw: bytes, summary_at: int | None = None) -> int:
    """The next offset > pos where a sound chunk starts, or the summary the footer names;
    len(data) if none."""
    limit = summary_at if summary_at is not None and summary_at > pos else len(data)
    at = pos + 1
    while True:
        at = raw.find(bytes([OP_CHUNK]), at, limit)
        if at < 0:
            break
        if _plausible_chunk(data, at):
            return at
        at += 1
    return limit


def scan(path: str | Path) -> Scan:
    """Walk every record of the .mcap at ``path`` (see the module's docstring)."""
    path = Path(path)
    raw = path.read_bytes()
    data = memoryview(raw)
    out = Scan(path=path, size=len(raw))
    if raw[:len(MAGIC)] != MAGIC:
        out.damage.append(Damage(0, min(len(raw), len(MAGIC)), "no MCAP magic at the start"))
    pos = len(MAGIC)
    chunk_index = -1
    data_end_at: int | None = None
    summary_at = _tail_summary(raw)

    def bad(start: int, end: int, what: str) -> None:
        out.damage.append(Damage(start, end, what))

    while pos < len(raw):
        if pos + _RECORD.size > len(raw):
            bad(pos, len(raw), "the file is cut off inside a record's header")
            break
        op, n = _RECORD.unpack_from(data, pos)
        body_at = pos + _RECORD.size
        if not 1 <= op <= _MAX_OP or body_at + n > len(raw):
            if body_at + n > len(raw) and 1 <= op <= _MAX_OP and \
                    _resync(data, pos, raw, summary_at) == len(raw):
                what = (f"the file is cut off inside a record (opcode 0x{op:02x}, "
                        f"{n:,} bytes announced, {len(raw) - body_at:,} there)")
                if op == OP_CHUNK:
                    chunk_index += 1
                    out.chunks += 1
                    rng = _CHUNK_HEAD.unpack_from(data, body_at)[:2] \
                        if body_at + 16 <= len(raw) else None
                    out.damage.append(Damage(pos, len(raw), what, chunk_index,
                                             (int(rng[0]), int(rng[1])) if rng else None))
                else:
                    bad(pos, len(raw), what)
                break
            nxt = _resync(data, pos, raw, summary_at)
            bad(pos, nxt, "unreadable bytes (no record framing)")
            if nxt == summary_at:
                data_end_at = data_end_at if data_end_at is not None else nxt
            pos = nxt
            continue
        body = data[body_at:body_at + n]
        try:
            if op == OP_CHUNK:
                chunk_index += 1
                out.chunks += 1
                try:
                    chunk = _parse_chunk(body, body_at)
                except (ValueError, struct.error, UnicodeDecodeError) as err:
                    rng = None
                    if n >= 16:
                        rng = _CHUNK_HEAD.unpack_from(body, 0)[:2]
                    out.damage.append(Damage(pos, body_at + n, str(err), chunk_index,
                                             (int(rng[0]), int(rng[1])) if rng else None))
                    pos = body_at + n
                    continue
                found: list[tuple[int, int, int, int, int]] = []
                try:
                    for sub_op, sub, at in _chunk_records(chunk):
                        if _definition(out, sub_op, sub):
                            continue
                        if sub_op == OP_MESSAGE:
                            cid, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(sub, 0)
                            found.append((pos, cid, log_ns, chunk.records_offset + at
                                          + _MESSAGE_HEAD.size if chunk.records_offset >= 0
                                          else -1, len(sub) - _MESSAGE_HEAD.size))
                except (ValueError, struct.error, UnicodeDecodeError) as err:
                    out.damage.append(Damage(pos, body_at + n, f"its records do not parse "
                                             f"({err})", chunk_index,
                                             (chunk.start_ns, chunk.end_ns)))
                    pos = body_at + n
                    continue
                if chunk.records_offset < 0:  # compressed: keep the bytes themselves
                    found = [(o, c, t, -1, 0) for o, c, t, _, _ in found]
                    out.compressed[pos] = chunk.records
                out.messages.extend(found)
            elif _definition(out, op, body):
                pass
            elif op == OP_MESSAGE:
                cid, _, log_ns, _ = _MESSAGE_HEAD.unpack_from(body, 0)
                out.messages.append((pos, cid, log_ns, body_at + _MESSAGE_HEAD.size,
                                     n - _MESSAGE_HEAD.size))
            elif op == OP_DATA_END:
                data_end_at = pos
                (crc,) = _U32.unpack_from(body, 0)
                if crc and zlib.crc32(data[:pos]) != crc:
                    bad(0, pos, "the data section's CRC does not match")
            elif op == OP_FOOTER:
                _footer(out, data, pos, body)
                end = body_at + n
                if raw[end:end + len(MAGIC)] != MAGIC:
                    bad(end, len(raw), "no MCAP magic after the footer")
                elif end + len(MAGIC) != len(raw):
                    bad(end + len(MAGIC), len(raw), "bytes after the closing magic")
                break
            elif op == OP_CHUNK_INDEX and data_end_at is not None:
                start_ns, end_ns, chunk_at = struct.unpack_from("<QQQ", body, 0)
                out.summary_chunks.append((chunk_at, start_ns, end_ns))
            elif op == OP_STATISTICS:
                _statistics(out, body)
        except (ValueError, struct.error, UnicodeDecodeError) as err:
            bad(pos, body_at + n, f"a record (opcode 0x{op:02x}) does not parse ({err})")
        pos = body_at + n
    else:
        if not out.complete:
            bad(len(raw), len(raw), "the file ends without a footer")
    if not out.complete and not any(d.end == len(raw) for d in out.damage):
        bad(len(raw), len(raw), "the file ends without a sound summary and footer")
    for d in out.damage:  # a chunk the summary indexed gives its time range
        if d.chunk is not None and d.log_range_ns is None:
            for chunk_at, start_ns, end_ns in out.summary_chunks:
                if chunk_at == d.start:
                    object.__setattr__(d, "log_range_ns", (start_ns, end_ns))
    return out


def _footer(out: Scan, data: memoryview, pos: int, body: memoryview) -> None:
    summary_start, _, crc = _FOOTER.unpack_from(body, 0)
    if summary_start == 0:
        out.damage.append(Damage(pos, pos, "the footer points at no summary"))
        return
    if crc and zlib.crc32(data[summary_start:pos + _RECORD.size + 8 + 8]) != crc:
        out.damage.append(Damage(summary_start, pos, "the summary's CRC does not match"))
        return
    out.complete = True


def _statistics(out: Scan, body: memoryview) -> None:
    p = 8 + 2 + 4 + 4 + 4 + 4  # message, schema, channel, attachment, metadata, chunk counts
    start_ns, end_ns = struct.unpack_from("<QQ", body, p)
    p += 16
    (n,) = _U32.unpack_from(body, p)
    p += 4
    counts = {}
    for _ in range(n // 10):
        cid, count = struct.unpack_from("<HQ", body, p)
        counts[cid] = count
        p += 10
    out.summary_counts = counts
    out.summary_range_ns = (start_ns, end_ns)


def message_bytes(sc: Scan, entry: tuple[int, int, int, int, int]) -> bytes:
    """The payload of one of ``sc.messages``."""
    record_at, cid, log_ns, at, n = entry
    if at >= 0:
        with sc.path.open("rb") as f:
            f.seek(at)
            return f.read(n)
    records = sc.compressed[record_at]
    chunk = _Chunk(0, 0, records, 0)
    for op, sub, _ in _chunk_records(chunk):
        if op == OP_MESSAGE:
            c, _, t, _ = _MESSAGE_HEAD.unpack_from(sub, 0)
            if (c, t) == (cid, log_ns):
                return bytes(sub[_MESSAGE_HEAD.size:])
    raise ValueError(f"message of channel {cid} at {log_ns} not found again")


def intact_messages(sc: Scan) -> Iterator[tuple[Channel, int, bytes]]:
    """(channel, log time ns, payload) of every intact message whose channel is known, in
    log-time order (file order among equal times)."""
    raw = sc.path.read_bytes()
    order = sorted(range(len(sc.messages)), key=lambda i: (sc.messages[i][2], i))
    for i in order:
        entry = sc.messages[i]
        channel = sc.channels.get(entry[1])
        if channel is None:
            continue
        at, n = entry[3], entry[4]
        yield channel, entry[2], raw[at:at + n] if at >= 0 else message_bytes(sc, entry)


# -- the recorder's verdict: is every message that was published in the bag? ------------


@dataclass(frozen=True)
class Verdict:
    """What a recording holds of what was published, per graph topic."""

    held: dict[str, int]  #: messages in the bag (/clock: as the recorder took them)
    published: dict[str, int]  #: what the recorder knows was published (at least)
    lost: dict[str, int]  #: messages the middleware reported lost
    timing: str  #: the plant's, "lockstep" or "realtime"; "" if unknown (lockstep's rule)

    def short(self) -> dict[str, int]:
        """topic -> held, of the topics more than SHORT_SLACK short of their published."""
        return {t: n for t, n in self.held.items() if n < self.published[t] - SHORT_SLACK}

    @property
    def complete(self) -> bool:
        return not self.short() and not any(self.lost.values())

    def describe(self) -> str:
        """"complete", or "incomplete: " and each short or lost topic with its counts."""
        if self.complete:
            return "complete"
        parts = [f"{t} {n:,} of {self.published[t]:,}" for t, n in self.short().items()]
        parts += [f"{t} {n:,} lost (the middleware reported)" for t, n in self.lost.items()
                  if n]
        return "incomplete: " + ", ".join(parts)

    def custom_data(self) -> dict[str, str]:
        """The metadata.yaml custom_data entries that keep this verdict with the bag."""
        return {VERDICT: self.describe(), TIMING: self.timing or "unknown",
                HELD: ", ".join(f"{t} {n}/{self.published[t]}" for t, n in self.held.items()),
                LOST: ", ".join(f"{t} {n}" for t, n in self.lost.items() if n)}


def judge(held: Mapping[str, int], lost: Mapping[str, int], timing: str | None) -> Verdict:
    """The verdict on a recording of the graph topics ``held`` (topic -> messages; the
    topics with none are left out), ``lost`` the messages the middleware reported lost.

    What was published, per topic: at least as many as each topic published with it
    (PUBLISHED_TOGETHER) holds; in lockstep (``timing`` "lockstep", or unknown: the
    plant's default) one a step on every topic, so as many as the longest holds. In real
    time a peer answers the steps it keeps up with, so only its own topics are compared.
    Any message the middleware reported lost makes the recording incomplete, in either.
    """
    counts = {t: n for t, n in held.items() if t in topics.GRAPH_TOPICS and n > 0}
    published = dict(counts)
    groups = [[t for t in group if t in counts] for group in PUBLISHED_TOGETHER]
    if timing in (None, "", "lockstep"):
        groups = [list(counts)]
    for group in groups:
        most = max((published[t] for t in group), default=0)
        published.update(dict.fromkeys(group, most))
    return Verdict(counts, published, {t: n for t, n in lost.items() if n},
                   timing or "")


def parse_counts(text: str) -> dict[str, tuple[int, int]]:
    """"topic held/published, ..." -> topic -> (held, published)."""
    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        topic, _, counts = part.rpartition(" ")
        held, _, published = counts.partition("/")
        try:
            out[topic] = (int(held), int(published or held))
        except ValueError:
            continue
    return out


# -- the bag: file and metadata.yaml -----------------------------------------------------


@dataclass
class TopicLoss:
    topic: str
    found: int
    expected: int | None  #: from the summary or metadata.yaml, when they are sound
    missing_steps: list[tuple[int, int]]  #: inclusive ranges of step indices k
    after_step: int | None = None  #: the file is cut: nothing known past this step

    def describe(self) -> str:
        parts = [f"{self.topic}: {self.found:,} messages intact"]
        if self.expected is not None:
            parts[0] += f" of {self.expected:,}"
        if self.missing_steps:
            parts.append("steps " + ", ".join(
                f"{a}" if a == b else f"{a}-{b}" for a, b in self.missing_steps[:8])
                + (", ..." if len(self.missing_steps) > 8 else "") + " lost")
        if self.after_step is not None:
            parts.append(f"the file is cut: what came after step {self.after_step} is unknown")
        return "; ".join(parts)


@dataclass
class BagReport:
    """What :func:`check_bag` found: the bag, its file, its damage and losses."""

    bag: Path
    mcap: Path | None
    damage: list[Damage]
    metadata_problems: list[str]
    losses: list[TopicLoss]
    scan: Scan | None = None
    step_ns: int | None = None
    start_ns: int | None = None
    repair_note: str | None = None  #: what an earlier ``uwarm repair`` dropped
    repaired_steps: list[tuple[int, int]] = field(default_factory=list)  #: and its steps
    #: the recorder's verdict when it was "incomplete: ..." (metadata.yaml custom_data)
    incomplete: str | None = None
    #: topic -> (held, published), as the recorder counted them
    held_of_published: dict[str, tuple[int, int]] = field(default_factory=dict)

    @property
    def file_damaged(self) -> bool:
        return bool(self.damage)

    @property
    def damaged(self) -> bool:
        return bool(self.damage or self.metadata_problems)

    @property
    def refused(self) -> bool:
        """Damaged, or a recording the recorder found incomplete: not a whole run."""
        return self.damaged or self.incomplete is not None

    def incomplete_line(self) -> str:
        """One line: the bag is an incomplete recording, with the topics and counts."""
        return f"{self.bag}: {self.incomplete_text()}"

    def incomplete_text(self) -> str:
        return (f"{self.incomplete} messages held of those published: a failed run "
                "(messages lost on the way; docs/faults.md)")

    def missing_steps(self) -> list[tuple[int, int]]:
        """Step ranges lost on any topic (merged)."""
        ranges = sorted([r for loss in self.losses for r in loss.missing_steps]
                        + self.repaired_steps)
        merged: list[tuple[int, int]] = []
        for a, b in ranges:
            if merged and a <= merged[-1][1] + 1:
                merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
            else:
                merged.append((a, b))
        return merged

    def describe(self) -> str:
        if not self.damaged:
            return self.incomplete_line()
        name = self.mcap if self.mcap is not None else self.bag
        lines = [f"{name}: damaged bag"]
        if self.incomplete is not None:
            lines.append(f"  {self.incomplete_line()}")
        lines += [f"  {d.describe()}" for d in self.damage]
        lines += [f"  metadata.yaml: {p}" for p in self.metadata_problems]
        lost = [loss for loss in self.losses if loss.missing_steps or loss.after_step is not None
                or (loss.expected is not None and loss.expected != loss.found)]
        if lost:
            lines.append("  lost:")
            lines += [f"    {loss.describe()}" for loss in lost]
        lines.append("  " + REPAIR_HINT.format(bag=self.bag))
        return "\n".join(lines)


def _mcap_of(path: Path) -> tuple[Path, Path | None, list[str]]:
    """(bag dir, its .mcap or None, problems finding it)."""
    if path.is_file():
        return path.parent, path, []
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}")
    files = sorted(p for p in path.glob("*.mcap") if not p.name.startswith("."))
    if len(files) == 1:
        return path, files[0], []
    found = ", ".join(p.name for p in files) or "none"
    return path, None, [f"expected one .mcap file in {path}, found {found}"]


def read_metadata(bag: Path) -> tuple[dict[str, Any] | None, list[str]]:
    """The rosbag2_bagfile_information of ``bag/metadata.yaml`` and what is wrong with it."""
    meta = bag / "metadata.yaml"
    if not meta.is_file():
        return None, [f"{meta} is missing"]
    try:
        doc = YAML(typ="safe").load(meta.read_text())
    except (YAMLError, UnicodeDecodeError, OSError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        return None, [f"{meta} is not valid YAML ({first})"]
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        return None, [f"{meta} has no rosbag2_bagfile_information mapping"]
    return info, []


def _metadata_problems(info: dict[str, Any], mcap: Path, found: dict[str, int]) -> list[str]:
    out = []
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or mcap.name not in names:
        out.append(f"relative_file_paths is {names!r}, not naming {mcap.name}")
    if info.get("storage_identifier") not in ("mcap", None):
        out.append(f"storage_identifier is {info.get('storage_identifier')!r}, not 'mcap'")
    topics = info.get("topics_with_message_count")
    if not isinstance(topics, list):
        out.append("topics_with_message_count is missing or not a list")
        return out
    listed: dict[str, int] = {}
    for entry in topics:
        try:
            listed[str(entry["topic_metadata"]["name"])] = int(entry["message_count"])
        except (KeyError, TypeError, ValueError):
            out.append(f"an entry of topics_with_message_count does not parse: {entry!r}")
    for topic, count in sorted(listed.items()):
        if topic not in found:
            out.append(f"lists {topic} ({count} messages), which the file does not have")
        elif found[topic] != count:
            out.append(f"says {topic} has {count:,} messages, the file has {found[topic]:,}")
    for topic in sorted(set(found) - set(listed)):
        out.append(f"does not list {topic} ({found[topic]:,} messages in the file)")
    total = info.get("message_count")
    if isinstance(total, int) and total != sum(found.values()) and not out:
        out.append(f"message_count is {total:,}, the file has {sum(found.values()):,}")
    return out


def _ranges(ks: np.ndarray) -> list[tuple[int, int]]:
    if ks.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(ks) > 1)
    starts = np.concatenate([[ks[0]], ks[breaks + 1]])
    ends = np.concatenate([ks[breaks], [ks[-1]]])
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True)]


def _losses(sc: Scan, meta_counts: dict[str, int]) -> tuple[list[TopicLoss], int | None,
                                                            int | None]:
    """Per topic: found, expected, the step ranges lost; (losses, step ns, start ns).

    A topic with one message per step (every graph topic) has its steps on a grid of its
    smallest spacing from the bag's first log time; the bag's span is that of the intact
    messages, the summary's statistics and the damaged chunks' headers.
    """
    times: dict[str, list[int]] = {}
    for _, cid, log_ns, _, _ in sc.messages:
        ch = sc.channels.get(cid)
        times.setdefault(ch.topic if ch else f"<channel {cid}>", []).append(log_ns)
    bounds = [t for v in times.values() for t in (min(v), max(v))]
    if sc.summary_range_ns is not None:
        bounds += list(sc.summary_range_ns)
    bounds += [t for d in sc.damage if d.log_range_ns is not None
               and d.log_range_ns[1] >= d.log_range_ns[0] for t in d.log_range_ns]
    lo, hi = (min(bounds), max(bounds)) if bounds else (None, None)
    cut = sc.summary_range_ns is None and any(d.end == sc.size for d in sc.damage)
    expected_of = {}
    if sc.summary_counts is not None:
        expected_of = {sc.channels[c].topic: n for c, n in sc.summary_counts.items()
                       if c in sc.channels}
    out, steps = [], []
    for topic in sorted(set(times) | set(expected_of) | set(meta_counts)):
        ts = np.unique(np.array(times.get(topic, []), dtype=np.int64))
        expected = expected_of.get(topic, meta_counts.get(topic))
        missing: list[tuple[int, int]] = []
        after = None
        diffs = np.diff(ts)
        if lo is not None and hi is not None and ts.size > 2 and np.all(diffs > 0):
            step = int(diffs.min())
            if np.all((ts - lo) % step == 0):
                steps.append(step)
                grid = np.arange(0, (hi - lo) // step + 1)
                missing = _ranges(np.setdiff1d(grid, (ts - lo) // step))
                if cut:
                    after = int((hi - lo) // step)
        out.append(TopicLoss(topic, int(ts.size), expected, missing, after))
    step_ns = max(set(steps), key=steps.count) if steps else None
    return out, step_ns, lo


def check_bag(path: str | Path) -> BagReport:
    """Scan a bag directory (or a .mcap file) and its metadata.yaml; see :class:`BagReport`."""
    bag, mcap, problems = _mcap_of(Path(path))
    if mcap is None:  # not a damaged bag: no bag at all
        raise ValueError(f"{problems[0]}: not a bag (a rosbag2 directory holds one)")
    sc = scan(mcap)
    found = sc.counts()
    meta_counts: dict[str, int] = {}
    info = None
    if Path(path).is_dir():
        info, meta_problems = read_metadata(bag)
        if info is not None:
            meta_problems = _metadata_problems(info, mcap, found)
            for entry in info.get("topics_with_message_count") or []:
                try:
                    meta_counts[str(entry["topic_metadata"]["name"])] = \
                        int(entry["message_count"])
                except (KeyError, TypeError, ValueError):
                    pass
        if sc.damaged:  # counts differ because of the damage: said once, there
            meta_problems = [p for p in meta_problems if " messages, the file has " not in p
                             and "message_count is" not in p]
        problems += meta_problems
    losses, step, start = _losses(sc, meta_counts if sc.damaged else {})
    note, noted, incomplete, counted = None, [], None, {}
    if Path(path).is_dir() and info is not None:
        custom = info.get("custom_data")
        custom = custom if isinstance(custom, dict) else {}
        if custom.get(REPAIR_NOTE):
            note = str(custom[REPAIR_NOTE])
            noted = parse_steps(str(custom.get(REPAIR_STEPS) or ""))
        verdict = str(custom.get(VERDICT) or "")
        if verdict.startswith("incomplete"):
            incomplete = verdict
        counted = parse_counts(str(custom.get(HELD) or ""))
    return BagReport(bag, mcap, sc.damage, problems, losses, sc, step, start, note, noted,
                     incomplete, counted)


def format_steps(ranges: list[tuple[int, int]]) -> str:
    return ",".join(f"{a}-{b}" for a, b in ranges)


def parse_steps(text: str) -> list[tuple[int, int]]:
    out = []
    for part in filter(None, text.split(",")):
        a, _, b = part.partition("-")
        try:
            out.append((int(a), int(b or a)))
        except ValueError:
            continue
    return out


def require_intact(path: str | Path, allow_damaged: bool = False) -> BagReport:
    """:func:`check_bag`, raising :class:`DamagedBagError` on damage unless allowed (an
    incomplete recording is read, its report saying so: ``uwarm plot`` refuses it)."""
    report = check_bag(path)
    if report.damaged and not allow_damaged:
        raise DamagedBagError(report)
    return report


def main(argv: list[str] | None = None) -> int:
    """``python -m uw_arm_sim.bag.integrity BAG``: nothing and 0 for a whole bag; else
    what is wrong (damage; an incomplete recording, in one line naming no path) and 1.
    run.sh's check of a run."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m uw_arm_sim.bag.integrity BAG", file=sys.stderr)
        return 2
    try:
        report = check_bag(args[0])
    except (OSError, ValueError) as err:
        print(err)
        return 1
    if not report.refused:
        return 0
    print(report.incomplete_text() if not report.damaged else report.describe())
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
