"""What every node's main() shares: signals and a spin loop that can end."""
from __future__ import annotations

import signal
from collections.abc import Callable

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def install_sigterm() -> None:
    """SIGINT and SIGTERM end a node as Ctrl-C does, so its finally block still runs.

    SIGINT is set too because a shell starts background jobs with it ignored.
    """
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


def spin_until(node: Node, stop: Callable[[], bool] = lambda: False) -> None:
    """Spin ``node`` alone until ``stop()`` is true, the context shuts down or Ctrl-C."""
    executor = fast_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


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
