"""The player node: what ``ros2 bag play`` does for the graph's bags (``uwarm play``).

It republishes a bag's CDR messages as they are (no deserialization), each topic
with the QoS its recording offered (metadata.yaml: reliable, volatile, depth 10000 for
the per-step topics; transient local, depth 1 for the latched ones), on the recorded
timing (uw_arm_sim.bag.playback). With ``clock`` it also publishes /clock, so nodes on
sim time follow the replay.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import Qos, QosTime
from rosgraph_msgs.msg import Clock

from uw_arm_sim.bag.playback import BagPlayback, play
from uw_arm_sim.graph import convert, topics
from uw_arm_sim.graph.convert import message_class
from uw_arm_sim.graph.runtime import WAIT_LOG_PERIOD_S  # how often a wait says so

#: How long ``uwarm play`` waits for its readers by default, s.
DEFAULT_READER_WAIT_S = 30.0

# rmw's "infinite" duration, as metadata.yaml writes it; rclpy's default means the same.
_INFINITE = QosTime(sec=9223372036, nsec=854775807)


def _duration(t: QosTime) -> Duration | None:
    if t == _INFINITE or (t.sec, t.nsec) == (0, 0):
        return None
    return Duration(seconds=t.sec, nanoseconds=t.nsec)


def qos_profile(qos: Qos) -> QoSProfile:
    """The rclpy QoSProfile of a bag's (rosbags) offered QoS."""
    keep_all = qos.history.name == "KEEP_ALL"
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=qos.depth if qos.depth > 0 else 10,
        reliability=ReliabilityPolicy[qos.reliability.name],
        durability=DurabilityPolicy[qos.durability.name],
        liveliness=LivelinessPolicy[qos.liveliness.name],
    )
    for name in ("deadline", "lifespan", "liveliness_lease_duration"):
        value = _duration(getattr(qos, name))
        if value is not None:
            setattr(profile, name, value)
    return profile


class Player(Node):
    """Publishers for a :class:`BagPlayback`'s topics (and /clock); :meth:`play` replays."""

    def __init__(self, playback: BagPlayback, clock: bool = False, **kwargs: Any) -> None:
        super().__init__("player", **kwargs)
        self.playback = playback
        self.pubs = {}
        for name, topic in playback.topics.items():
            try:
                msg_cls = message_class(topic.msgtype)
            except ValueError as err:
                raise ValueError(f"{name}: {err}") from None
            # relative: a bag of any graph replays into the player's namespace
            self.pubs[name] = self.create_publisher(msg_cls, topics.relative(name),
                                                    qos_profile(topic.qos))
        self.clock_pub = (
            self.create_publisher(
                Clock, topics.relative(topics.CLOCK), qos_profile(playback.clock_qos))
            if clock
            else None
        )

    def wait_for_readers(self, timeout_s: float, settle_s: float = 1.0,
                         log: Any = None) -> list[str]:
        """Return once some reader has matched a played topic and the matches have not
        changed for ``settle_s`` (the readers' discovery has settled); the topics read.
        TimeoutError when no reader came within ``timeout_s``. Says every few seconds what
        it waits for."""
        start = time.monotonic()
        deadline, said = start + timeout_s, start
        last: dict[str, int] = {}
        steady_since = start
        while True:
            now = time.monotonic()
            counts = {t: p.get_subscription_count() for t, p in self.pubs.items()}
            if counts != last:
                last, steady_since = counts, now
            read = [t for t, n in counts.items() if n > 0]
            if read and now - steady_since >= settle_s:
                return read
            if now >= deadline:
                raise TimeoutError(
                    f"no reader of {', '.join(self.pubs) or 'any topic'} within {timeout_s:g} s;"
                    " start the readers first, or pass --no-wait to play regardless")
            if log is not None and now - said >= WAIT_LOG_PERIOD_S:
                said = now
                log.info(f"waiting for a reader of {', '.join(self.pubs)} "
                         f"({now - start:.0f} s of at most {timeout_s:g} s; --no-wait: play "
                         "regardless)")
            time.sleep(0.01)

    def wait_for_subscribers(self, timeout_s: float) -> None:
        """Return once every played topic has a subscriber; TimeoutError naming those without."""
        deadline = time.monotonic() + timeout_s
        while True:
            missing = [t for t, p in self.pubs.items() if p.get_subscription_count() < 1]
            if not missing:
                return
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"no subscriber within {timeout_s} s on {', '.join(missing)}"
                )
            time.sleep(0.01)

    def _publish_clock(self, t_ns: int) -> None:
        assert self.clock_pub is not None
        self.clock_pub.publish(Clock(clock=convert.stamp_from_ns(t_ns, Time)))

    def play(self, rate: float = 1.0) -> int:
        """One pass over the bag on its timing; returns the number of messages published."""
        return play(
            self.playback.messages(),
            self.playback.start_ns,
            rate,
            lambda topic, raw: self.pubs[topic].publish(raw),
            self._publish_clock if self.clock_pub is not None else None,
        )

    def wait_for_acks(self, timeout_s: float) -> bool:
        """Hold on until every matched reader has acknowledged what was published."""
        pubs = [*self.pubs.values(), *([self.clock_pub] if self.clock_pub else [])]
        timeout = Duration(seconds=timeout_s)
        return all(p.wait_for_all_acked(timeout) for p in pubs)


def _check_times(rate: float, delay_s: float, wait_for_subscribers_s: float | None,
                 wait_for_readers_s: float | None) -> None:
    """ValueError naming the flag of a rate or a time that is not a number > 0 (>= 0)."""
    from uw_arm_sim.graph.introspect import check_seconds

    if not 0.0 < rate < float("inf"):
        raise ValueError(f"--rate must be a number > 0, got {rate!r}")
    check_seconds("--delay", delay_s, allow_zero=True)
    check_seconds("--wait-for-subscribers", wait_for_subscribers_s)
    check_seconds("--wait", wait_for_readers_s)


def _wait_for_readers(node: Player, wait_for_subscribers_s: float | None,
                      wait_for_readers_s: float | None) -> None:
    """A reader on every played topic, or (else) one on any and discovery settled."""
    if wait_for_subscribers_s is not None:
        node.wait_for_subscribers(wait_for_subscribers_s)
    elif wait_for_readers_s is not None:
        read = node.wait_for_readers(wait_for_readers_s, log=node.get_logger())
        node.get_logger().info(f"readers matched on {', '.join(read)}")


def _play(node: Player, playback: BagPlayback, rate: float, loop: bool, clock: bool) -> int:
    """The bag played once (or until Ctrl-C with ``loop``); the messages of the last pass."""
    node.get_logger().info(
        f"playing {playback.message_count} messages on {len(playback.topics)} "
        f"topics from {playback.path} at rate {rate}{' with /clock' if clock else ''}"
    )
    while True:
        count = node.play(rate)
        if not loop:
            return count


def _finish(node: Player, count: int, ack_timeout_ms: int, keep_alive: bool) -> None:
    """After the last message: the readers' acknowledgements, and with ``keep_alive``
    the publishers kept until Ctrl-C."""
    log = node.get_logger()
    # ros2 bag play's --wait-for-all-acked: < 0 no wait, 0 no limit, else ms.
    if ack_timeout_ms >= 0 and not node.wait_for_acks(
        ack_timeout_ms / 1000 if ack_timeout_ms else -1.0
    ):
        log.warning(f"some readers did not acknowledge within {ack_timeout_ms} ms")
    log.info(f"played {count} messages")
    if keep_alive:  # late readers still get the latched topics (transient local)
        log.info("keeping the publishers alive until Ctrl-C")
        while node.context.ok():
            time.sleep(0.1)


def main(
    bag: str,
    selection: list[str] | None = None,
    rate: float = 1.0,
    loop: bool = False,
    clock: bool = False,
    delay_s: float = 0.0,
    wait_for_subscribers_s: float | None = None,
    ack_timeout_ms: int = 10000,
    keep_alive: bool = False,
    ros_args: list[str] | None = None,
    allow_damaged: bool = False,
    wait_for_readers_s: float | None = DEFAULT_READER_WAIT_S,
) -> int:
    """Replay ``bag`` (once, or until Ctrl-C with ``loop``); 0 when done.

    First it waits (at most ``wait_for_readers_s``; None: not at all) until a reader
    has matched a played topic and discovery has settled, so readers started before it
    get every message; ``wait_for_subscribers_s`` waits instead for a reader on every
    played topic.

    Then waits up to ``ack_timeout_ms`` for matched readers to acknowledge (as
    ``ros2 bag play --wait-for-all-acked``), so a reliable reader loses nothing;
    with ``keep_alive`` (rosbag's ``--keep-alive``) it then stays until Ctrl-C.
    """
    from rclpy.signals import SignalHandlerOptions

    from uw_arm_sim.graph.runtime import install_sigterm

    _check_times(rate, delay_s, wait_for_subscribers_s, wait_for_readers_s)
    with BagPlayback(bag, selection, clock=clock, allow_damaged=allow_damaged) as playback:
        if playback.damage:
            print(f"uwarm play: playing the intact messages only:\n{playback.damage}",
                  file=sys.stderr)
        context = rclpy.Context()
        rclpy.init(
            args=["uwarm-play", "--ros-args", *(ros_args or [])],
            context=context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        install_sigterm()
        node = None
        try:
            node = Player(playback, clock=clock, context=context)
            _wait_for_readers(node, wait_for_subscribers_s, wait_for_readers_s)
            if delay_s > 0.0:
                time.sleep(delay_s)
            count = _play(node, playback, rate, loop, clock)
            _finish(node, count, ack_timeout_ms, keep_alive)
            return 0
        except KeyboardInterrupt:
            return 0
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
