"""What ``uwarm play`` replays, and when: bag selection, QoS and timing, ROS-free.

A bag is replayed in log-time order. Message m goes out at ``(t_m - t_start) / rate``
seconds of wall time after playback starts, t_start being the bag's start, as
``ros2 bag play`` does. With ``clock``, the player publishes /clock itself, carrying
each message's log time right before the first message of that time (what
``ros2 bag play --clock-topics-all`` does); the recorded /clock then only marks
time and is not republished, so /clock is never published twice.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos, QosDurability, QosReliability
from rosbags.rosbag2 import Reader

from uw_arm_sim.bag import integrity
from uw_arm_sim.bag.bagio import contract_qos
from uw_arm_sim.bag.bagio import offered_qos as bag_offered_qos
from uw_arm_sim.graph import topics

_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class PlayTopic:
    """One topic to replay: its type, the QoS to offer, how many messages it has."""

    name: str
    msgtype: str
    qos: Qos
    count: int


def offered_qos(profiles: list[Qos]) -> Qos:
    """One QoS that serves every reader the recorded publishers served (rosbag2's rule).

    Reliable only if every recorded publisher was, transient local likewise; the
    graph's contract QoS when the bag recorded none.
    """
    if not profiles:
        return contract_qos()
    first = profiles[0]
    reliable = all(p.reliability == QosReliability.RELIABLE for p in profiles)
    transient = all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    return first._replace(
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient else QosDurability.VOLATILE,
    )


def _qos_of(conn: Connection) -> Qos:
    ext = conn.ext
    if not isinstance(ext, ConnectionExtRosbag2):  # a damaged bag's channel: the graph's QoS
        return bag_offered_qos(conn.topic)
    return offered_qos(ext.offered_qos_profiles)


class _IntactReader:
    """The intact messages of a damaged bag, with the little of rosbags' Reader that
    :class:`BagPlayback` uses (connections, start_time, message_count, messages)."""

    def __init__(self, report: integrity.BagReport) -> None:
        assert report.scan is not None
        self.scan = report.scan
        counts = self.scan.counts()
        self.connections = [
            Connection(id=c.id, topic=c.topic, msgtype=s.name, msgdef=None,  # type: ignore
                       digest="", msgcount=counts.get(c.topic, 0), ext=None,  # type: ignore
                       owner=None)
            for c in self.scan.channels.values()
            if (s := self.scan.schemas.get(c.schema_id)) is not None]
        times = [t for _, _, t, _, _ in self.scan.messages]
        self.message_count = len(times)
        self.start_time = min(times) if times else 0

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def messages(self, connections: list[Connection]) -> Iterator[tuple[Connection, int, bytes]]:
        wanted = {c.id: c for c in connections}
        for channel, log_ns, raw in integrity.intact_messages(self.scan):
            if channel.id in wanted:
                yield wanted[channel.id], log_ns, raw


class BagPlayback:
    """The topics and messages of a bag to replay; use as a context manager.

    ``selection`` names the topics to play (default: all); a name the bag does not
    have is a ValueError naming the bag's topics. With ``clock``, the recorded
    /clock is not replayed (the player publishes its own).
    """

    def __init__(
        self, path: str | Path, selection: list[str] | None = None, clock: bool = False,
        allow_damaged: bool = False,
    ) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"bag {self.path} does not exist")
        report = integrity.require_intact(self.path, allow_damaged)
        #: what is damaged, when the bag is and the intact messages are played
        self.damage = report.describe() if report.damaged else None
        self.reader: Reader | _IntactReader = (
            _IntactReader(report) if report.damaged else Reader(self.path))
        self.reader.open()
        try:
            by_topic = {c.topic: c for c in self.reader.connections}
            wanted = list(dict.fromkeys(selection)) if selection else list(by_topic)
            unknown = [t for t in wanted if t not in by_topic]
            if unknown:
                raise ValueError(
                    f"topic(s) {', '.join(unknown)} not in bag {self.path}; "
                    f"it has {', '.join(sorted(by_topic))}"
                )
            self._connections = [by_topic[t] for t in wanted]
            # With clock, a recorded /clock only marks time: never republished.
            self._ticks_only = topics.CLOCK if clock else None
            self.topics = {
                c.topic: PlayTopic(c.topic, c.msgtype, _qos_of(c), c.msgcount)
                for c in self._connections
                if c.topic != self._ticks_only
            }
            recorded_clock = by_topic.get(topics.CLOCK)
            #: The QoS of the player's own /clock: the recorded one's, else the graph's.
            self.clock_qos = _qos_of(recorded_clock) if recorded_clock else contract_qos()
            self.start_ns = self.reader.start_time if self.reader.message_count else 0
        except BaseException:
            self.reader.close()
            raise

    def __enter__(self) -> BagPlayback:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        self.reader.close()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def messages(self) -> Iterator[tuple[str, int, bytes | None]]:
        """(topic, log time ns, CDR bytes) of the selected topics, in log-time order.

        A recorded /clock the player replaces comes with None: a time mark only.
        """
        if not self._connections:
            return
        for conn, log_ns, raw in self.reader.messages(connections=self._connections):
            yield conn.topic, log_ns, None if conn.topic == self._ticks_only else raw


def play(
    messages: Iterable[tuple[str, int, bytes | None]],
    start_ns: int,
    rate: float,
    publish: Callable[[str, bytes], None],
    publish_clock: Callable[[int], None] | None = None,
    *,
    now: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Publish ``messages`` on the recorded timing scaled by 1 / ``rate``; returns the count.

    ``publish_clock(t_ns)``, when given, is called once per distinct log time, right
    before the first message of that time. A message without bytes only marks a
    time (for the clock): it is not published nor counted.
    """
    if not rate > 0.0:
        raise ValueError(f"rate must be > 0, got {rate!r}")
    t0 = now()
    count = 0
    last_clock: int | None = None
    for topic, log_ns, raw in messages:
        due = t0 + (log_ns - start_ns) / _NS_PER_S / rate
        delay = due - now()
        if delay > 0.0:
            sleep(delay)
        if publish_clock is not None and log_ns != last_clock:
            publish_clock(log_ns)
            last_clock = log_ns
        if raw is not None:
            publish(topic, raw)
            count += 1
    return count
