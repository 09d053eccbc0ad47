"""The one way tests (and benchmarks) start the project's executables as processes.

:class:`Processes` starts installed executables (``<prefix>/lib/uw_arm/<node>``, or
``ros2 run uw_arm <node>`` where asked) each in a process group of its own, and signals
each group as a terminal's Ctrl-C does, so a ``ros2 run`` wrapper and its node both get
the signal. :class:`Graph` is one lockstep run (recorder, ocean, controller, plant, as
run.sh starts them) built on it; :func:`run_graph` runs one to the end. Also here: the
one-process :func:`reference` and :func:`assert_bag_is_reference`,
:func:`spin_until` for nodes spun in the test's own process, and :func:`patient` for
run.sh's scenario files. A Graph's plant waits PEER_TIMEOUT_S for its peers.
:func:`cpu_seconds` and :func:`thread_stats` read a process's CPU and its threads' from
/proc (Linux).
"""
from __future__ import annotations

import dataclasses
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.preflight import parse_overrides, write_in_namespace
from uw_arm_sim.experiment.scenario import load_scenario
from uw_arm_sim.graph import topics

LIB = Path(sys.prefix) / "lib" / "uw_arm"
REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / "config" / "paper_case.yaml"
STEPS = 300
NODES = ("recorder", "ocean", "controller", "plant")
#: The plant's peer_timeout and start_timeout in a Graph, s: a run that must equal the
#: reference should not turn into a fault run because the shared test machine held a
#: peer for 2 s (the default; 10 s for step 0). Fault tests set their own.
PEER_TIMEOUT_S = 30.0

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


def spin_until(executor: Any, condition: Callable[[], bool], deadline_s: float = 20.0) -> None:
    """Spin ``executor`` until ``condition()`` holds; fail at the deadline (s)."""
    deadline = time.monotonic() + deadline_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met before the deadline"
        executor.spin_once(timeout_sec=0.01)


#: bag_arrays key -> simulate key
REFERENCE_KEYS = {"q": "q", "dq": "dq", "effort": "effort", "commands": "tau",
                  "estimates": "a_hat", "actual": "actual", "qd": "qd", "dqd": "dqd",
                  "hydro_points": "points", "current": "current", "wave": "wave"}


def patient(scenario_text: str) -> str:
    """A parameter file's text with the plant's peer_timeout and start_timeout at
    PEER_TIMEOUT_S, for a run.sh test: a peer the shared test machine holds for 2 s must
    not end the run."""
    head = "plant:\n  ros__parameters:\n"
    assert head in scenario_text and "_timeout" not in scenario_text
    return scenario_text.replace(head, f"{head}    peer_timeout: {PEER_TIMEOUT_S}\n"
                                 f"    start_timeout: {PEER_TIMEOUT_S}\n", 1)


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


class Graph:
    """One lockstep run: recorder, ocean, controller and plant as processes.

    Started as run.sh starts them; ``prefix(node)`` is put before a node's command line
    (``ip netns exec NS``). Each node's output goes to ``<logs>/<node>.log``.
    """

    def __init__(self, bag: Path, mode: str, env: dict[str, str], steps: int = STEPS, *,
                 params: Path = PARAMS, prefix: Callable[[str], Sequence[str]] = lambda node: (),
                 recorder_params: Sequence[str] = (), plant_params: Sequence[str] = (),
                 logs: Path | None = None, recorder: bool = True,
                 executables: dict[str, Sequence[str]] | None = None,
                 ros2_run: bool = False, peer_timeout: float = PEER_TIMEOUT_S,
                 namespace: str = "") -> None:
        """``recorder=False``: the three nodes alone; ``executables``: node -> the
        command to start instead of lib/uw_arm/<node> (its ROS arguments follow);
        ``peer_timeout``: the plant's (``plant_params`` may set it again); ``namespace``:
        every node under /``namespace`` (-r __ns:=, ``params`` named for it as run.sh
        names them)."""
        self.bag, self.mode, self.env, self.steps = Path(bag), mode, env, steps
        self.prefix = prefix
        self.logs = Path(logs) if logs is not None else self.bag.parent / f"{self.bag.name}.logs"
        exe = {node: command(node, ros2_run) for node in NODES} | dict(executables or {})
        readers = f"min_subscriptions:={2 if recorder else 1}"  # the peers (1), a recorder
        settings = {  # node -> -p NODE:...: readers each node's first answers must reach
            "ocean": [readers], "controller": [readers, f"mode:={mode}"],
            "plant": [readers, f"steps:={steps}", f"peer_timeout:={peer_timeout}",
                      f"start_timeout:={PEER_TIMEOUT_S}", *plant_params]}
        ros_args = ["--ros-args"]
        if namespace:
            # under /NS the node's section of the file (-p names no namespace), as run.sh
            ros_args += ["-r", f"__ns:=/{namespace}"]
            self.logs.mkdir(parents=True, exist_ok=True)
            params = write_in_namespace(params, namespace, self.logs / "params.yaml",
                                        parse_overrides([f"{node}:{a}" for node, given in
                                                         settings.items() for a in given]))
            settings = {}

        def p(node: str) -> list[str]:
            return [a for given in settings.get(node, ()) for a in ("-p", f"{node}:{given}")]

        common = [*ros_args, "--params-file", str(params)]
        self.commands = {  # the recorder: no scenario file; one node a process, -p reaches it
            "recorder": [*exe["recorder"], *ros_args, "-p", f"bag_path:={self.bag}",
                         *(a for r in recorder_params for a in ("-p", r))],
            "ocean": [*exe["ocean"], *common, *p("ocean")],
            "controller": [*exe["controller"], *common, *p("controller")],
            "plant": [*exe["plant"], *common, *p("plant")],
        }
        if not recorder:
            del self.commands["recorder"]
        self.nodes = [node for node in NODES if node in self.commands]
        self.processes = Processes(env)
        self.procs: dict[str, subprocess.Popen] = {}
        self.started_at = 0.0

    def start(self) -> Graph:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.started_at = time.monotonic()
        for node in self.nodes:
            with (self.logs / f"{node}.log").open("wb") as log:
                self.procs[node] = self.processes.start(
                    [*self.prefix(node), *self.commands[node]], stdout=log,
                    stderr=subprocess.STDOUT)
        return self

    def signal(self, node: str, sig: int) -> None:
        """``sig`` to the node's process group (SIGINT: as Ctrl-C in its terminal)."""
        signal_group(self.procs[node], sig)

    def log(self, node: str) -> str:
        path = self.logs / f"{node}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def logs_tail(self, lines: int = 15) -> str:
        return "\n".join(f"--- {node} ---\n" + "\n".join(self.log(node).splitlines()[-lines:])
                         for node in self.nodes)

    def wait_for_log(self, node: str, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.log(node):
            proc = self.procs[node]
            assert proc.poll() is None, f"{node} exited {proc.returncode}\n{self.logs_tail()}"
            assert time.monotonic() < deadline, f"no {text!r} from {node}\n{self.logs_tail()}"
            time.sleep(0.02)

    def finish(self, timeout: float = 120.0) -> dict[str, int]:
        """Wait for the plant, then Ctrl-C the others; every exit status."""
        plant = self.procs["plant"]
        try:
            plant.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"plant still running after {timeout} s\n"
                                 f"{self.logs_tail()}") from None
        others = [n for n in self.nodes if n != "plant"]
        for node in others:
            self.signal(node, signal.SIGINT)
        status = {"plant": plant.returncode}
        for node in others:
            try:  # past runtime.SHUTDOWN_GRACE_S a node prints its stacks and exits 1
                status[node] = self.procs[node].wait(timeout=60)
            except subprocess.TimeoutExpired:
                raise AssertionError(f"{node} still running 60 s after SIGINT\n"
                                     f"{self.logs_tail(40)}") from None
        if any(status.values()):
            print(self.logs_tail(40))  # pytest shows it with the failed assertion
        return status

    def stop(self, grace: float = 15.0) -> list[str]:
        """End whatever still runs: Ctrl-C, then SIGKILL after ``grace`` s; the killed."""
        killed = self.processes.stop(grace)
        return [node for node, proc in self.procs.items() if proc in killed]

    def __enter__(self) -> Graph:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_graph(bag: Path, mode: str, env: dict[str, str], steps: int = STEPS,
              params: Path = PARAMS, timeout: float = 120.0) -> None:
    """One lockstep run to its end; asserts every node exits 0 and the recorder found
    no topic short of the run's steps."""
    with Graph(bag, mode, env, steps, params=params) as graph:
        status = graph.finish(timeout)
        assert status == dict.fromkeys(graph.nodes, 0), graph.logs_tail(40)
        assert "topics short" not in graph.log("recorder"), graph.logs_tail(40)


def reference(mode: str, steps: int, params: Path = PARAMS) -> dict[str, np.ndarray]:
    """The one-process run of a paper-plant scenario in ``mode``, cut to ``steps``."""
    sc = load_scenario(params, mode=mode)
    return simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps)))


def assert_bag_is_reference(bag: Path, ref: dict[str, np.ndarray], steps: int | None = None,
                            atol: float = 1e-12) -> None:
    """The bag holds steps 0..steps of every graph topic (all N+1 if None) equal to ``ref``."""
    run = bagio.bag_arrays(bag)
    n = len(ref["t"]) if steps is None else steps + 1
    # t is an integer ns over 1e9 on both sides (the stamp; (k dt_ns) / 1e9): one division
    # of the same integer, exact on any machine.
    assert_array_equal(run["t"][:n], ref["t"][:n])
    for key, ref_key in REFERENCE_KEYS.items():
        assert len(run[key]) >= n, f"{key}: {len(run[key])} rows, expected {n}"
        assert_allclose(run[key][:n], ref[ref_key][:n], rtol=0, atol=atol, err_msg=key)


def topic_counts(bag: Path) -> dict[str, int]:
    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    return {topic: counts.get(topic, 0) for topic in topics.GRAPH_TOPICS}
