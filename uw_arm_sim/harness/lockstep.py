"""One lockstep run of the process graph (recorder, ocean, controller, plant), as run.sh
starts it, and the one-process run it must equal.

:class:`Graph` is one run built on :class:`~uw_arm_sim.harness.processes.Processes`;
:func:`run_graph` runs one to the end; :func:`reference` is the one-process loop of the
same scenario; :func:`patient` gives run.sh's scenario files the same peer timeouts.
A Graph's plant waits PEER_TIMEOUT_S for its peers.
"""
from __future__ import annotations

import dataclasses
import signal
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.preflight import parse_overrides, write_in_namespace
from uw_arm_sim.experiment.scenario import load_scenario, scenario_path
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.processes import Processes, command, signal_group

#: The paper case's scenario file, shipped (config/paper_case.yaml).
PARAMS = scenario_path("paper_case")
STEPS = 300
NODES = ("recorder", "ocean", "controller", "plant")
#: The plant's peer_timeout and start_timeout in a Graph, s: a run that must equal the
#: reference should not turn into a fault run because the shared test machine held a
#: peer for 2 s (the default; 10 s for step 0). Fault tests set their own.
PEER_TIMEOUT_S = 30.0


def patient(scenario_text: str) -> str:
    """A parameter file's text with the plant's peer_timeout and start_timeout at
    PEER_TIMEOUT_S, for a run.sh test: a peer the shared test machine holds for 2 s must
    not end the run."""
    head = "plant:\n  ros__parameters:\n"
    assert head in scenario_text and "_timeout" not in scenario_text
    return scenario_text.replace(head, f"{head}    peer_timeout: {PEER_TIMEOUT_S}\n"
                                 f"    start_timeout: {PEER_TIMEOUT_S}\n", 1)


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


def topic_counts(bag: Path) -> dict[str, int]:
    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    return {topic: counts.get(topic, 0) for topic in topics.GRAPH_TOPICS}
