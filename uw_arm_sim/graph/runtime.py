"""What every node's main() shares: one runner, signals and a spin loop that can end."""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from uw_arm_sim.graph import middleware, realtime, teardown
from uw_arm_sim.graph.params import UnknownParameterError, asks_for_help, refusal
from uw_arm_sim.graph.qos import matched

#: After SIGINT or SIGTERM a node has this long to end cleanly (wait for acks, destroy
#: itself); then faulthandler prints every thread's stack and exits with 1, so that a
#: hang in the middleware ends, and shows where it was.
SHUTDOWN_GRACE_S = 30.0
WATCHDOG = "shutdown-watchdog"
#: exit status of a node whose parameters were refused at start
EXIT_BAD_PARAMETER = 2

N = TypeVar("N", bound=Node)


def spin(node: Node) -> int:
    """The default spin of :func:`run_node`: until the context ends; a clean stop is 0."""
    spin_until(node)
    return 0


def run_node(name: str, make: Callable[[], N], args: list[str] | None = None, *,
             refused: str | None = None, spin: Callable[[N], int] = spin,
             interrupted: Callable[[N | None], int] = lambda node: 0,
             close: Callable[[N], None] = lambda node: None,
             usage: Callable[[], str] | None = None) -> int:
    """The ``main`` of every node (ros2/demos' shape): init, make, spin, clean up.

    Before rclpy.init the process's Fast DDS profile is chosen (graph.middleware). ``make``
    builds the node after rclpy.init (a ValueError from it is a refused parameter: one
    line on stderr after ``refused``, default the name, exit EXIT_BAD_PARAMETER); the
    real-time options of ``name`` (graph.realtime) are applied to the node's process,
    and both are logged; ``spin`` runs it and gives the exit status; Ctrl-C, SIGINT
    or SIGTERM end the spin between callbacks (:func:`install_stop_handlers`) and give
    ``interrupted(node)``. Then ``close``,
    the wait for acknowledgements (``node.wait_for_acks()``), destroy and shutdown, in
    that order, whatever happened; destroy and shutdown within teardown.TEARDOWN_S.
    ``-h``/``--help`` before ``--ros-args``: ``usage()`` printed, 0, no node started.
    """
    if usage is not None and asks_for_help(sys.argv if args is None else args):
        print(usage())
        return 0
    profile = middleware.choose_profile()
    if not init(name, args):
        return EXIT_BAD_PARAMETER
    install_stop_handlers()
    node = None
    status = 1  # an exception that escapes
    try:
        node = make()
        node.get_logger().info(profile)
        realtime.apply(name, node.get_logger().info)
        status = spin(node)
        if stop_requested():
            status = interrupted(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        status = interrupted(node)
    except (ValueError, ParameterException) as err:
        # an unknown key reads as the node names it: "<node>: unknown parameter ..."
        prefix = name if isinstance(err, UnknownParameterError) else refused or name
        text = refusal(err) if isinstance(err, ParameterException) else err
        print(f"{prefix}: {text}", file=sys.stderr)
        status = EXIT_BAD_PARAMETER
    finally:
        if node is not None:
            close(node)
            node.wait_for_acks()  # type: ignore[attr-defined]
        # Everything is acknowledged: a teardown that hangs (seen in destroy_node) ends
        # with the run's status after teardown.TEARDOWN_S, its stacks printed.
        teardown.exit_after(teardown.TEARDOWN_S, status)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


def init(name: str, args: list[str] | None) -> bool:
    """rclpy.init of an executable's ROS arguments; False after one line on stderr
    (``<name>: bad ROS arguments: ...``) when rcl cannot parse them (``-p x:=``, a
    missing params file): the caller exits EXIT_BAD_PARAMETER."""
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as err:  # rclpy's RCLError: "failed to initialize rcl: ..."
        text = str(err).removeprefix("failed to initialize rcl: ")
        print(f"{name}: bad ROS arguments: {text.split(', at ')[0]}", file=sys.stderr)
        return False
    return True


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


_STOP = threading.Event()


def _request_stop(signum: int, frame: object) -> None:
    _STOP.set()


def stop_requested() -> bool:
    """A SIGINT or SIGTERM came (:func:`install_stop_handlers`): spin loops end."""
    return _STOP.is_set()


def _watch_for_signal(wakeup: int) -> None:
    # The C-level handler writes to the wakeup fd even while the main thread is stuck in
    # C code and cannot run _interrupt; this thread then starts the grace period.
    os.read(wakeup, 1)
    faulthandler.dump_traceback_later(SHUTDOWN_GRACE_S, exit=True)


def install_stop_handlers() -> None:
    """SIGINT and SIGTERM set a flag (:func:`stop_requested`) that the node's spin loop
    checks between callbacks, so a node ends cleanly (no exception can land inside a
    callback), within SHUTDOWN_GRACE_S.

    SIGINT is set too because a shell starts background jobs with it ignored.
    """
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    _start_watchdog()


def install_sigterm() -> None:
    """For tools without callbacks of their own to protect (uwarm topics, echo, play):
    SIGINT and SIGTERM raise KeyboardInterrupt, as Ctrl-C does, so a blocking call ends
    and the finally blocks run, within SHUTDOWN_GRACE_S.

    SIGINT is set too because a shell starts background jobs with it ignored.
    """
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    _start_watchdog()


def _start_watchdog() -> None:
    if not any(t.name == WATCHDOG for t in threading.enumerate()):
        wakeup, notify = os.pipe()
        os.set_blocking(notify, False)
        signal.set_wakeup_fd(notify, warn_on_full_buffer=False)
        threading.Thread(target=_watch_for_signal, args=(wakeup,), name=WATCHDOG,
                         daemon=True).start()


def spin_until(node: Node, stop: Callable[[], bool] = lambda: False) -> None:
    """Spin ``node`` alone until ``stop()`` is true, the context shuts down or a stop is
    requested (SIGINT, SIGTERM)."""
    executor = fast_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop() and not stop_requested():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


#: How often a node waiting to start says what for, s.
WAIT_LOG_PERIOD_S = 3.0


def when_matched(node: Node, needed: dict[Any, int], then: Callable[[], None],
                 period_s: float = 0.01) -> None:
    """Call ``then()`` (once) when each publisher of ``needed`` has matched its readers
    (:func:`uw_arm_sim.graph.qos.matched`): the graph's publishers are volatile, so a node
    takes its first input only when what it will publish in answer reaches every reader
    that needs it from the first message on (a peer, a recorder)."""
    since = [time.monotonic()] * 2  # [first, last said]

    def check() -> None:
        if all(matched(node, pub, n) for pub, n in needed.items()):
            timer.cancel()
            node.destroy_timer(timer)
            then()
            return
        now = time.monotonic()
        if now - since[1] >= WAIT_LOG_PERIOD_S:  # say what it waits for
            since[1] = now
            missing = [f"{pub.topic_name} has {pub.get_subscription_count()} of {n} readers"
                       for pub, n in needed.items() if not matched(node, pub, n)]
            node.get_logger().info(f"waiting {now - since[0]:.0f} s to answer: "
                                   f"{'; '.join(missing)} (min_subscriptions sets the "
                                   "readers needed)")

    # Wall time: on sim time (use_sim_time) the node's clock stands still until /clock.
    timer = node.create_timer(period_s, check, clock=Clock(clock_type=ClockType.STEADY_TIME))


def fast_executor(context: Context | None = None) -> Executor:
    """rclpy's C++ events executor where there is one, else the single-threaded one.

    The Python SingleThreadedExecutor takes ~170 us a message here (about 6,000
    messages/s), short of the graph's ~10 a millisecond; the events executor
    (rclpy >= 7.1.4) takes ~50,000/s.
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


class TopicErrors:
    """A node's errors about its inputs: at most one a second for each topic.

    rclpy's ``throttle_duration_sec`` throttles a call site, so a flood of bad
    messages on one topic would hide the first error about another for a second.
    """

    def __init__(self, logger: Any, period_s: float = 1.0) -> None:
        self.logger, self.period_s = logger, period_s
        self.last: dict[str, float] = {}

    def __call__(self, topic: str, text: str) -> None:
        """Log ``<topic>: <text>`` unless this topic had an error in the last period."""
        now = time.monotonic()
        if now - self.last.get(topic, -self.period_s - 1.0) >= self.period_s:
            self.last[topic] = now
            self.logger.error(f"{topic}: {text}")


def take_waiting(sub: Any) -> int:
    """Take every message the subscription's reader holds, each to its callback, without
    an executor; how many."""
    count = 0
    while True:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
        if taken is None:
            return count
        sub.callback(taken[0])
        count += 1


def wait_for_acks(publishers: Iterable[Any], timeout_s: float = 5.0,
                  logger: Any = None) -> list[str]:
    """Hold each publisher's last messages until every reader has them (reliable QoS),
    ``timeout_s`` for all of them together: a reader that died never acknowledges, and
    a wait per publisher would add up at shutdown. The topics not acknowledged in time,
    each named in a warning on ``logger``: a reader there may miss their last messages."""
    deadline = time.monotonic() + timeout_s
    late = []
    for pub in publishers:
        if pub is not None:
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(seconds=left)):
                late.append(pub.topic_name)
    if late and logger is not None:
        logger.warning(f"not every reader acknowledged {', '.join(late)} within {timeout_s:g} s "
                       "(a reader that died, or one far behind): its copy may lack the last "
                       "messages")
    return late
