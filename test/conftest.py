"""Shared fixtures and the suite's two rules.

1. Every test gets a ROS domain of its own. A node left over from one test would keep
   publishing to the next one on the same domain (and the latched topics,
   /robot_description and /plant/arm_description, would hand it their message).
   Each pytest process (each xdist worker) locks a block of domains no other test run
   on the machine holds, and lends each test the one least recently used.
2. A test that starts a process is marked ``process`` (``pytestmark =
   pytest.mark.process`` in its module, or on the test). An unmarked test that starts
   one fails, naming the command, so ``./test.sh --quick`` (``-m "not process and not
   slow"``) really starts none.

rclpy is imported by the fixtures that need it, not here: a run of pure tests loads
no ROS.
"""
from __future__ import annotations

import faulthandler
import multiprocessing.util
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

# Fast DDS maps domains 0..232 to ports; blocks of 16 from 100 give 8 blocks (run.sh's
# graphs take 1..100, scripts/setup_venv.sh). Each pytest process (an xdist worker, or a
# run alone) holds one block under an exclusive lock for its life, so test runs of other
# trees on the same machine never share a domain; the lock goes with the process.
BLOCKS, BLOCK_SIZE, FIRST_DOMAIN = 8, 16, 100
BLOCK_WAIT_S = 600.0
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)


def _claim_block() -> tuple[int, Any]:
    """(first domain of a block no other test process holds, its open lock file)."""
    import fcntl
    import tempfile

    locks = Path(tempfile.gettempdir()) / "uw_arm_test_domains"
    locks.mkdir(exist_ok=True)
    first = (int(os.environ.get("ROS_DOMAIN_ID", "0")) + _WORKER) % BLOCKS
    deadline = time.monotonic() + BLOCK_WAIT_S
    while True:
        for i in range(BLOCKS):
            block = (first + i) % BLOCKS
            f = open(locks / f"block-{block}.lock", "w")
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            return FIRST_DOMAIN + block * BLOCK_SIZE, f
        if time.monotonic() > deadline:
            raise RuntimeError(f"all {BLOCKS} blocks of test domains in {locks} are held by "
                               f"other test runs for {BLOCK_WAIT_S:.0f} s")
        time.sleep(1.0)


# A SIGKILLed participant stays matched until its lease ends (Fast DDS: 20 s), so a
# domain that had processes is handed out again only this long after its test ended.
LEASE_S = 25.0
#: programs a pure test may start: matplotlib asks fontconfig for the fonts once
HELPER_PROGRAMS = {"fc-list", "fc-match"}


class DomainPool:
    """A block of domains, each lent to one test at a time, least recently first. The
    block is claimed at the first loan, so an xdist controller, which runs no test,
    holds none."""

    def __init__(self, size: int = BLOCK_SIZE) -> None:
        self.size = size
        #: free domain -> when it may be lent again (monotonic s); None until claimed
        self.free: dict[int, float] | None = None
        self.had_processes: set[int] = set()
        self._lock: Any = None

    def take(self) -> int:
        if self.free is None:
            base, self._lock = _claim_block()
            self.free = {d: 0.0 for d in range(base, base + self.size)}
        domain = min(self.free, key=self.free.__getitem__)
        ready_at = self.free.pop(domain)
        # Waits only when the last 16 tests that started processes took under LEASE_S.
        while time.monotonic() < ready_at:
            time.sleep(max(0.0, min(0.5, ready_at - time.monotonic())))
        return domain

    def give_back(self, domain: int) -> None:
        """In-process nodes leave nothing behind; processes may have been SIGKILLed."""
        assert self.free is not None, "give_back before take"
        killed = domain in self.had_processes
        self.had_processes.discard(domain)
        self.free[domain] = time.monotonic() + LEASE_S if killed else 0.0


DOMAINS = DomainPool()


def _program(args: Any) -> str:
    first = args if isinstance(args, str | bytes | os.PathLike) else next(iter(args), "")
    return os.path.basename(os.fsdecode(first).split()[0]) if first else ""


#: seconds before a test's deadline (pytest-timeout) at which every thread's stack is dumped
STACKS_BEFORE_S = 5.0


def pytest_timeout_set_timer(item: pytest.Item, settings: Any) -> None:
    """Before pytest-timeout fails a hung test (its signal method shows only the main
    thread), dump every thread's stack to the run's stderr, at that test's own deadline."""
    from _pytest.faulthandler import fault_handler_stderr_fd_key

    if settings.timeout and settings.timeout > 2 * STACKS_BEFORE_S:
        faulthandler.dump_traceback_later(settings.timeout - STACKS_BEFORE_S,
                                          file=item.config.stash[fault_handler_stderr_fd_key])


def pytest_timeout_cancel_timer(item: pytest.Item) -> None:
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(autouse=True)
def _processes_are_marked(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """Fail a test that starts a process without the ``process`` mark (rule 2)."""
    if request.node.get_closest_marker("process") is not None:
        yield
        return
    started: list[str] = []
    execute_child = subprocess.Popen._execute_child  # type: ignore[attr-defined]

    def guarded(self: subprocess.Popen, args: Any, *rest: Any, **kw: Any) -> Any:
        if _program(args) not in HELPER_PROGRAMS:
            started.append(repr(args))
        return execute_child(self, args, *rest, **kw)

    def spawn(path: Any, args: Any, passfds: Any) -> int:
        started.append(repr(args))
        return spawnv_passfds(path, args, passfds)

    spawnv_passfds = multiprocessing.util.spawnv_passfds
    monkeypatch.setattr(subprocess.Popen, "_execute_child", guarded)
    monkeypatch.setattr(multiprocessing.util, "spawnv_passfds", spawn)
    yield
    if started:
        pytest.fail(f"{request.node.nodeid} started a process but is not marked 'process' "
                    f"(pytest.mark.process): {started[0]}", pytrace=False)


@pytest.fixture
def domain_id():
    """A domain no other test is using, nor used in the last LEASE_S."""
    domain = DOMAINS.take()
    yield domain
    DOMAINS.give_back(domain)


def ament_prefix_path() -> str:
    """AMENT_PREFIX_PATH with this venv (where uw_arm is installed) first, as
    scripts/setup_venv.sh exports it: so ``ros2 run uw_arm ...`` finds the package when
    pytest runs without it sourced."""
    given = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return os.pathsep.join(dict.fromkeys([sys.prefix, *given]))


@pytest.fixture
def ros_env(domain_id: int) -> dict[str, str]:
    """The environment for executables started as processes, on the test's domain (and
    the venv on AMENT_PREFIX_PATH, ROS_DISTRO jazzy unless set, as setup_venv.sh has them)."""
    DOMAINS.had_processes.add(domain_id)
    return {**os.environ, "ROS_DOMAIN_ID": str(domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "AMENT_PREFIX_PATH": ament_prefix_path(),
            "ROS_DISTRO": os.environ.get("ROS_DISTRO", "jazzy")}


@pytest.fixture
def context(domain_id: int):
    """A private rclpy context on the test's domain."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    yield ctx
    rclpy.try_shutdown(context=ctx)


PAPER_PARAMS = Path(__file__).resolve().parent.parent / "config" / "paper_case.yaml"


@pytest.fixture
def launch(ros_env: dict[str, str]):
    """Start installed executables as processes on the test's domain (uw_arm_sim.harness);
    whatever still runs at the end is Ctrl-C'd, then killed, group by group.

    ``launch("plant", "-p", "plant:steps:=10")`` runs ``lib/uw_arm/plant --ros-args
    --params-file config/paper_case.yaml -p plant:steps:=10``.
    """
    from uw_arm_sim.harness.processes import Processes

    processes = Processes(ros_env)

    def start(executable: str, *ros_args: str, params: Path | None = PAPER_PARAMS,
              **popen: object) -> subprocess.Popen:
        args = ["--ros-args", *(["--params-file", str(params)] if params else []), *ros_args]
        return processes.start(executable, *args, **popen)

    yield start
    processes.stop(grace=5.0)
    assert processes.left_running() == [], "a started process (or its group) outlived the test"


class Probe:
    """An in-process node on the test's domain: watches /clock, sets parameters."""

    def __init__(self, context: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rosgraph_msgs.msg import Clock

        from uw_arm_sim.graph import convert, topics
        from uw_arm_sim.graph.qos import peer_qos

        self.node = Node("probe", context=context)
        self.ns_from_stamp = convert.ns_from_stamp
        self.latest_ns = -1
        # Depth 1: the latest time at once, even when matched after the run began
        # (a deep-history reader that matches late first catches up on the history).
        self.node.create_subscription(Clock, topics.CLOCK, self.on_clock, peer_qos())
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def on_clock(self, msg: Any) -> None:
        self.latest_ns = self.ns_from_stamp(msg.clock)

    def spin_until(self, condition: Any, deadline_s: float = 60.0) -> None:
        deadline = time.monotonic() + deadline_s
        while not condition():
            assert time.monotonic() < deadline, "condition not met before the deadline"
            self.executor.spin_once(timeout_sec=0.02)

    def set_parameters(self, node_name: str, params: list) -> Any:
        from rclpy.parameter_client import AsyncParameterClient

        client = AsyncParameterClient(self.node, node_name)
        self.spin_until(lambda: client.services_are_ready(), 20.0)
        future = client.set_parameters(params)
        self.spin_until(future.done, 20.0)
        return future.result().results


@pytest.fixture
def probe(context: Any):
    """A :class:`Probe` on the test's domain."""
    p = Probe(context)
    yield p
    p.executor.shutdown()
    p.node.destroy_node()
