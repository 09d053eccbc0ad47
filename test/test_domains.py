"""Runs do not cross: two process graphs on two ROS domains at once, each its own reference.

Also the helpers the other process-graph tests and the benchmarks share:
:class:`Graph` (the four executables of one run, as run.sh starts them),
:func:`reference` and :func:`assert_bag_is_reference`.
"""
from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment.closed_loop import simulate
from uw_arm_sim.experiment.scenario import load_scenario
from uw_arm_sim.graph import topics

pytestmark = pytest.mark.integration

LIB = Path(sys.prefix) / "lib" / "uw_arm"
REPO = Path(__file__).resolve().parent.parent
PARAMS = REPO / "config" / "paper_case.yaml"
STEPS = 300
NODES = ("recorder", "ocean", "controller", "plant")

#: bag_arrays key -> simulate key
REFERENCE_KEYS = {"q": "q", "dq": "dq", "effort": "effort", "commands": "tau",
                  "estimates": "a_hat", "actual": "actual", "qd": "qd", "dqd": "dqd",
                  "hydro_points": "points", "current": "current", "wave": "wave"}


def reference(mode: str, steps: int) -> dict[str, np.ndarray]:
    """The one-process run of the paper case in ``mode``, cut to ``steps``."""
    sc = load_scenario(PARAMS, mode=mode)
    return simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run, steps=steps)))


def assert_bag_is_reference(bag: Path, ref: dict[str, np.ndarray], steps: int | None = None,
                            atol: float = 1e-12) -> None:
    """The bag holds steps 0..steps of every graph topic (all N+1 if None) equal to ``ref``."""
    run = bagio.bag_arrays(bag)
    n = len(ref["t"]) if steps is None else steps + 1
    assert_array_equal(run["t"][:n], ref["t"][:n])
    for key, ref_key in REFERENCE_KEYS.items():
        assert len(run[key]) >= n, f"{key}: {len(run[key])} rows, expected {n}"
        assert_allclose(run[key][:n], ref[ref_key][:n], rtol=0, atol=atol, err_msg=key)


def topic_counts(bag: Path) -> dict[str, int]:
    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    return {topic: counts.get(topic, 0) for topic in topics.GRAPH_TOPICS}


class Graph:
    """One lockstep run: recorder, ocean, controller and plant as processes.

    Started as run.sh and test_graph_processes start them, from <prefix>/lib/uw_arm;
    ``prefix(node)`` is put before a node's command line (``ip netns exec NS``).
    Each node's output goes to ``<logs>/<node>.log``.
    """

    def __init__(self, bag: Path, mode: str, env: dict[str, str], steps: int = STEPS, *,
                 prefix: Callable[[str], Sequence[str]] = lambda node: (),
                 recorder_params: Sequence[str] = (), plant_params: Sequence[str] = (),
                 logs: Path | None = None, recorder: bool = True,
                 executables: dict[str, Sequence[str]] | None = None) -> None:
        """``recorder=False``: the three nodes alone; ``executables``: node -> the
        command to start instead of lib/uw_arm/<node> (its ROS arguments follow)."""
        self.bag, self.mode, self.env, self.steps = Path(bag), mode, env, steps
        self.prefix = prefix
        self.logs = Path(logs) if logs is not None else self.bag.parent / f"{self.bag.name}.logs"
        exe = {node: [LIB / node] for node in NODES} | dict(executables or {})
        common = ["--ros-args", "--params-file", str(PARAMS)]
        self.commands = {
            "recorder": [*exe["recorder"], "--ros-args", "-p", f"recorder:bag_path:={self.bag}",
                         *(a for p in recorder_params for a in ("-p", f"recorder:{p}"))],
            "ocean": [*exe["ocean"], *common],
            "controller": [*exe["controller"], *common, "-p", f"controller:mode:={mode}"],
            "plant": [*exe["plant"], *common, "-p", f"plant:steps:={steps}",
                      "-p", f"plant:min_subscriptions:={2 if recorder else 1}",
                      *(a for p in plant_params for a in ("-p", f"plant:{p}"))],
        }
        if not recorder:
            del self.commands["recorder"]
        self.nodes = [node for node in NODES if node in self.commands]
        self.procs: dict[str, subprocess.Popen] = {}
        self.started_at = 0.0

    def start(self) -> Graph:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.started_at = time.monotonic()
        for node in self.nodes:
            with (self.logs / f"{node}.log").open("wb") as log:
                self.procs[node] = subprocess.Popen(
                    [*self.prefix(node), *map(str, self.commands[node])], env=self.env,
                    stdout=log, stderr=subprocess.STDOUT)
        return self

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
            self.procs[node].send_signal(signal.SIGINT)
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
        alive = {n: p for n, p in self.procs.items() if p.poll() is None}
        for proc in alive.values():
            proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        killed = []
        for node, proc in alive.items():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                killed.append(node)
        return killed

    def __enter__(self) -> Graph:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@pytest.fixture
def second_domain_id():
    """Another domain for the same test, from conftest's pool."""
    import conftest  # the fixture module pytest loaded; its pool lends the block

    domain = conftest.DOMAINS.take()
    conftest.DOMAINS.had_processes.add(domain)
    yield domain
    conftest.DOMAINS.give_back(domain)


def test_two_graphs_on_two_domains_side_by_side_do_not_cross(
        tmp_path, ros_env, domain_id, second_domain_id):
    runs = {"adaptive_robust": domain_id, "baseline": second_domain_id}
    graphs = {mode: Graph(tmp_path / mode, mode, {**ros_env, "ROS_DOMAIN_ID": str(domain)})
              for mode, domain in runs.items()}
    try:
        for graph in graphs.values():
            graph.start()
        status = {mode: graph.finish() for mode, graph in graphs.items()}
    finally:
        for graph in graphs.values():
            graph.stop()
    for mode, graph in graphs.items():
        assert status[mode] == dict.fromkeys(status[mode], 0), f"{mode}\n{graph.logs_tail()}"
        # A crossed graph would double the plant's inputs and the recorder's messages.
        assert "second message" not in graph.log("plant"), graph.logs_tail()
        assert topic_counts(graph.bag) == dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1)
        assert_bag_is_reference(graph.bag, reference(mode, STEPS))
    # The two runs differ: each followed its own controller.
    a, b = (bagio.bag_arrays(g.bag)["commands"] for g in graphs.values())
    assert np.max(np.abs(a - b)) > 1e-3

