"""uw_arm_sim.graph.progress's line as the plant draws it; uw_arm_sim.graph.runtime: input
errors per topic, the shutdown's ack wait."""
from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from uw_arm_sim.graph import runtime
from uw_arm_sim.graph.progress import Progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def plant_progress(stream: io.StringIO, steps: int, clock) -> Progress:
    """The plant node's line (plant/node.py): steps, sim time, on a terminal only."""
    return Progress(steps, "plant", unit="steps", stream=stream, period=None, redraw=0.25,
                    clock=clock, sim_dt=0.001, started=False)


def test_progress_line_updates_in_place_on_a_terminal():
    screen = Terminal()
    now = [0.0]
    progress = plant_progress(screen, 3000, lambda: now[0])
    assert screen.getvalue() == ""  # nothing before the first step
    for k in (0, 1000, 2000, 3000):
        progress.reach(k)
        now[0] += 1.0
    progress.close()
    text = screen.getvalue()
    lines = text.split("\r")[1:]
    assert len(lines) == 4 and text.endswith("\n") and text.count("\n") == 1
    assert "3000/3000 steps, 3.0 s, t = 3.000 s, 1.00x real time" in lines[-1], lines[-1]


def test_progress_is_quiet_when_not_on_a_terminal():
    piped = io.StringIO()
    now = [0.0]
    progress = plant_progress(piped, 10, lambda: now[0])
    for k in range(11):
        progress.reach(k)
        now[0] += 100.0
    progress.close()
    assert piped.getvalue() == ""


@pytest.mark.parametrize("redraw", [0.25])
def test_progress_is_rate_limited(redraw):
    screen = Terminal()
    progress = Progress(100, "plant", unit="steps", stream=screen, period=None, redraw=redraw,
                        clock=lambda: 5.0, started=False)  # no time passes
    for k in range(1, 100):
        progress.reach(k)
    assert screen.getvalue().count("\r") == 1  # the first report only, none after
    progress.reach(100)
    assert screen.getvalue().count("\r") == 2  # the last one always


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
