"""Executables started as processes, each in a process group of its own, and what
/proc says of them (Linux): for the tests and the benchmarks.

:class:`Processes` starts installed executables (``<prefix>/lib/uw_arm/<node>``, or
``ros2 run uw_arm <node>`` where asked) and signals each group as a terminal's Ctrl-C
does, so a ``ros2 run`` wrapper and its node both get the signal. :func:`cpu_seconds`
and :func:`thread_stats` read a process's CPU and its threads'.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: Where the install puts the executables (setup.py, launchers/).
LIB = Path(sys.prefix) / "lib" / "uw_arm"
CLK_TCK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int, tid: int | str | None = None) -> float | None:
    """User + system CPU s of process ``pid`` (or of its thread ``tid``); None once it
    has ended."""
    path = Path(f"/proc/{pid}") if tid is None else Path(f"/proc/{pid}/task/{tid}")
    try:
        fields = (path / "stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def thread_stats(pid: int) -> dict[str, tuple[float, int, int]]:
    """Thread kind ("python", "dds.shm", "dds.ev", ...: the name without its numbers) ->
    (CPU s, voluntary, involuntary context switches), summed over the process's threads."""
    out: dict[str, tuple[float, int, int]] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        task = Path(f"/proc/{pid}/task/{tid}")
        try:
            kind = re.sub(r"[.\d]+$", "", (task / "comm").read_text().strip())
            status = (task / "status").read_text()
        except OSError:  # the thread or the process ended
            continue
        cpu = cpu_seconds(pid, tid)
        switches = [re.search(rf"^{name}_ctxt_switches:\s+(\d+)", status, re.MULTILINE)
                    for name in ("voluntary", "nonvoluntary")]
        if cpu is None or not all(switches):
            continue
        vol, invol = (int(m.group(1)) for m in switches if m)
        was = out.get(kind, (0.0, 0, 0))
        out[kind] = (was[0] + cpu, was[1] + vol, was[2] + invol)
    return out


def ros2() -> str | None:
    """The real ros2cli's ``ros2`` on PATH (or in this venv), None where it is absent."""
    found = shutil.which("ros2")
    if found is None and (Path(sys.prefix) / "bin" / "ros2").exists():
        found = str(Path(sys.prefix) / "bin" / "ros2")
    return found


def command(executable: str, ros2_run: bool = False) -> list[str]:
    """How to start ``executable``: lib/uw_arm/<executable>, or ``ros2 run uw_arm ...``."""
    if ros2_run:
        exe = ros2()
        if exe is None:
            raise RuntimeError("ros2 is not installed here")
        return [exe, "run", "uw_arm", executable]
    return [str(LIB / executable)]


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    """Send ``sig`` to the process group ``proc`` leads (as a terminal's Ctrl-C does)."""
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def interrupt(*procs: subprocess.Popen, timeout: float = 60.0) -> list[int]:
    """Ctrl-C each process's group, then every exit status (in order)."""
    for proc in procs:
        signal_group(proc, signal.SIGINT)
    return [proc.wait(timeout=timeout) for proc in procs]


class Processes:
    """Executables started as processes, each leading its own process group.

    ``start`` returns the Popen; ``stop`` Ctrl-Cs every group still running and SIGKILLs
    a group that outlives ``grace``; ``pids`` are all those started, to check none is left.
    """

    def __init__(self, env: dict[str, str], ros2_run: bool = False) -> None:
        self.env, self.ros2_run = env, ros2_run
        self.procs: list[subprocess.Popen] = []

    def start(self, executable: str | Sequence[str], *args: str, **popen: Any) -> subprocess.Popen:
        cmd = command(executable, self.ros2_run) if isinstance(executable, str) \
            else list(map(str, executable))
        proc = subprocess.Popen([*cmd, *map(str, args)], env=self.env, start_new_session=True,
                                **popen)
        self.procs.append(proc)
        return proc

    def signal(self, proc: subprocess.Popen, sig: int) -> None:
        """``sig`` to the process group ``proc`` leads (SIGINT: a terminal's Ctrl-C)."""
        signal_group(proc, sig)

    def stop(self, grace: float = 15.0) -> list[subprocess.Popen]:
        """End whatever still runs: Ctrl-C each group, SIGKILL it after ``grace`` s."""
        alive = [p for p in self.procs if p.poll() is None]
        for proc in alive:
            signal_group(proc, signal.SIGINT)
        deadline = time.monotonic() + grace
        killed = []
        for proc in alive:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                signal_group(proc, signal.SIGKILL)
                proc.wait()
                killed.append(proc)
        return killed

    def left_running(self) -> list[int]:
        """PIDs of started processes, or members of their groups, still alive."""
        alive = []
        for proc in self.procs:
            try:
                os.killpg(proc.pid, 0)
                alive.append(proc.pid)
            except ProcessLookupError:
                pass
            except PermissionError:
                alive.append(proc.pid)
        return alive
