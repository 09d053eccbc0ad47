"""uw_arm_sim.graph.runtime: the progress line, input errors per topic, the shutdown's ack wait."""
from __future__ import annotations

import io
import logging
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uw_arm_sim.graph import runtime


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_line_updates_in_place_on_a_terminal(monkeypatch):
    screen = Terminal()
    monkeypatch.setattr(runtime.sys, "stderr", screen)
    clock = iter(range(100))
    monkeypatch.setattr(runtime.time, "monotonic", lambda: float(next(clock)))
    progress = runtime.Progress(logging.getLogger("plant"), steps=3000, dt=0.001)
    for k in (0, 1000, 2000, 3000):
        progress.update(k)
    progress.close()
    text = screen.getvalue()
    lines = text.split("\r")[1:]
    assert len(lines) == 3 and text.endswith("\n") and text.count("\n") == 1
    assert "t =    3.000 s  step 3000/3000" in lines[-1]
    assert "x real time" in lines[-1]


def test_progress_is_quiet_when_not_on_a_terminal(monkeypatch):
    piped = io.StringIO()
    monkeypatch.setattr(runtime.sys, "stderr", piped)
    progress = runtime.Progress(logging.getLogger("plant"), steps=10, dt=0.001)
    for k in range(11):
        progress.update(k)
    progress.close()
    assert piped.getvalue() == ""


@pytest.mark.parametrize("period", [0.25])
def test_progress_is_rate_limited(monkeypatch, period):
    screen = Terminal()
    monkeypatch.setattr(runtime.sys, "stderr", screen)
    monkeypatch.setattr(runtime.time, "monotonic", lambda: 5.0)  # no time passes
    progress = runtime.Progress(logging.getLogger("plant"), steps=100, dt=0.001, period=period)
    for k in range(1, 100):
        progress.update(k)
    assert screen.getvalue().count("\r") == 1  # the first update only, none after


class Errors:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def error(self, text: str) -> None:
        self.lines.append(text)


def test_input_errors_are_throttled_per_topic(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(runtime.time, "monotonic", lambda: now[0])
    logger = Errors()
    errors = runtime.TopicErrors(logger, period_s=1.0)
    errors("/a", "bad 1")
    errors("/a", "bad 2")  # within the second: dropped
    errors("/b", "bad 3")  # another topic: logged
    now[0] += 0.999
    errors("/a", "bad 4")
    now[0] += 0.001
    errors("/a", "bad 5")  # a second after /a's last error
    assert logger.lines == ["/a: bad 1", "/b: bad 3", "/a: bad 5"]


def test_shutdown_waits_for_acks_once_for_all_publishers(monkeypatch):
    """A dead reader never acknowledges: three publishers share one 5 s budget."""
    now = [0.0]
    monkeypatch.setattr(runtime.time, "monotonic", lambda: now[0])
    given = []

    class Publisher:
        def __init__(self, topic_name: str) -> None:
            self.topic_name = topic_name

        def wait_for_all_acked(self, timeout) -> bool:
            given.append(timeout.nanoseconds / 1e9)
            now[0] += given[-1]  # waits it all out
            return False

    warnings = []
    logger = type("Logger", (), {"warning": lambda self, text: warnings.append(text)})()
    late = runtime.wait_for_acks([Publisher("/a"), None, Publisher("/b"), Publisher("/c")],
                                 timeout_s=5.0, logger=logger)
    assert given == [5.0, 0.0, 0.0] and now[0] == 5.0
    assert late == ["/a", "/b", "/c"]
    assert len(warnings) == 1 and "/a, /b, /c within 5 s" in warnings[0]


def test_shutdown_says_nothing_when_every_reader_acknowledged():
    class Publisher:
        topic_name = "/a"

        def wait_for_all_acked(self, timeout) -> bool:
            return True

    logger = type("Logger", (), {"warning": lambda self, text: pytest.fail(text)})()
    assert runtime.wait_for_acks([Publisher(), Publisher()], logger=logger) == []


HUNG_SHUTDOWN = """
import threading
from uw_arm_sim.graph import runtime
runtime.SHUTDOWN_GRACE_S = 1.0
runtime.install_sigterm()
runtime.install_sigterm()  # once is enough: one watchdog
try:  # the SIGINT may come as soon as this is printed
    print(sum(t.name == runtime.WATCHDOG for t in threading.enumerate()), flush=True)
    threading.Event().wait()
except KeyboardInterrupt:
    print("interrupted", flush=True)
    lock = threading.Lock()
    lock.acquire()
    lock.acquire()  # a shutdown that never ends
"""


@pytest.mark.process
def test_a_node_whose_shutdown_hangs_is_ended_with_its_stacks(tmp_path):
    """SIGINT starts the grace period; past it, every thread's stack and exit 1."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    proc = subprocess.Popen([sys.executable, "-c", HUNG_SHUTDOWN], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    assert proc.stdout.readline() == "1\n"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert out == "interrupted\n" and proc.returncode == 1
    # faulthandler's dump: the main thread where it hung (the script's line 14)
    assert "most recent call first" in err and 'File "<string>", line 14' in err, err
