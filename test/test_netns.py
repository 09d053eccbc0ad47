"""Across hosts: the nodes in three network namespaces joined by veth links, still in lockstep.

Each of plant (with the recorder beside it), ocean and controller runs in a
network namespace of its own, made here with ``ip netns``: a veth pair from each
to a bridge in a fourth namespace, addresses 10.231.0.1-3/24 that exist only
inside these namespaces (nothing is routed anywhere else). Between the namespaces
every message goes over UDPv4 and a veth link, as between hosts; the links' byte
counters and the processes' shared-memory mappings show it:

- with SUBNET discovery Fast DDS takes ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, so no
  process maps a Fast DDS shared-memory file at all;
- under LOCALHOST discovery rmw_fastrtps builds the transports itself (shared
  memory and UDPv4; the variable is ignored), but Fast DDS offers shared memory
  only to a participant with its host id, a hash of the IPv4 addresses it sees,
  which differ from namespace to namespace. So plant and recorder, in one
  namespace, share memory as on one host; no process maps a file of a process in
  another namespace.

Discovery (what works, found by trying, see benchmarks/netns.py):
- ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the project's default) does not cross:
  the plant never matches its peers;
- SUBNET crosses: SPDP multicast over the bridge;
- LOCALHOST with ROS_STATIC_PEERS listing the three addresses crosses too
  (unicast discovery only); OFF with the same peers does not.

Skipped, saying why, where namespaces cannot be made (no iproute2, not root,
no CAP_SYS_ADMIN in a container).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from graph_harness import Graph, assert_bag_is_reference, reference, topic_counts

from uw_arm_sim.graph import middleware, topics

pytestmark = pytest.mark.process

STEPS = 300
#: namespace of each node (the recorder records on the plant's host)
HOST_OF = {"plant": "plant", "recorder": "plant", "ocean": "ocean", "controller": "controller"}
HOSTS = ("plant", "ocean", "controller")


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)


class Netns:
    """Namespaces <prefix>-{plant,ocean,controller} on a bridge in <prefix>-hub.

    Host i (1, 2, 3 in HOSTS order) has eth0 = 10.231.0.i/24. ``up()`` raises
    RuntimeError with ip's message when a step fails; ``down()`` removes all.
    """

    SUBNET = "10.231.0"

    def __init__(self, prefix: str | None = None) -> None:
        self.prefix = prefix or f"uwa{uuid.uuid4().hex[:6]}"
        self.hub = f"{self.prefix}-hub"

    def ns(self, host: str) -> str:
        return f"{self.prefix}-{host}"

    def address(self, host: str) -> str:
        return f"{self.SUBNET}.{HOSTS.index(host) + 1}"

    def _run(self, *args: str) -> None:
        result = _ip(*args)
        if result.returncode != 0:
            raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")

    def up(self) -> Netns:
        try:
            self._run("netns", "add", self.hub)
            self._run("-n", self.hub, "link", "set", "lo", "up")
            self._run("-n", self.hub, "link", "add", "br0", "type", "bridge")
            self._run("-n", self.hub, "link", "set", "br0", "up")
            for i, host in enumerate(HOSTS, start=1):
                ns = self.ns(host)
                self._run("netns", "add", ns)
                self._run("-n", ns, "link", "set", "lo", "up")
                self._run("link", "add", "eth0", "netns", ns, "type", "veth",
                          "peer", "name", f"port{i}", "netns", self.hub)
                self._run("-n", self.hub, "link", "set", f"port{i}", "master", "br0")
                self._run("-n", self.hub, "link", "set", f"port{i}", "up")
                self._run("-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0")
                self._run("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self.down()
            raise
        return self

    def down(self) -> None:
        for ns in (*map(self.ns, HOSTS), self.hub):
            _ip("netns", "del", ns)

    def exec_prefix(self, node: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns(HOST_OF[node])]

    def rx_bytes(self, host: str) -> int:
        """Bytes host's eth0 has received (its veth link from the bridge)."""
        out = _ip("-n", self.ns(host), "-s", "-j", "link", "show", "eth0").stdout
        return int(json.loads(out)[0]["stats64"]["rx"]["bytes"])

    def static_peers(self) -> str:
        return ";".join(self.address(h) for h in HOSTS)


def discovery_env(env: dict[str, str], net: Netns, how: str) -> dict[str, str]:
    """The nodes' environment for discovery ``how``: 'subnet' or 'static_peers'."""
    out = {k: v for k, v in env.items()
           if k not in ("ROS_STATIC_PEERS", "FASTDDS_BUILTIN_TRANSPORTS")}
    if how == "subnet":
        out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        # Fast DDS's own transports apply under SUBNET: UDPv4 alone, no shared memory.
        out["FASTDDS_BUILTIN_TRANSPORTS"] = "UDPv4"
    elif how == "static_peers":
        out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        out["ROS_STATIC_PEERS"] = net.static_peers()
    else:
        raise ValueError(how)
    return out


def shm_files(group: int) -> set[str]:
    """The Fast DDS shared-memory files that the processes of process group ``group``
    map: each participant's segment, and the ports it listens on or pushes to."""
    files = set()
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            if os.getpgid(int(proc.name)) != group:
                continue
            maps = (proc / "maps").read_text()
        except OSError:
            continue  # the process ended meanwhile
        files |= {path.name for path, _, _ in middleware.shm_mappings(maps)}
    return files


def netns_unavailable() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "iproute2's ip is not installed (apt-get install iproute2)"
    if os.geteuid() != 0:
        return "not root: ip netns needs CAP_SYS_ADMIN and CAP_NET_ADMIN"
    probe = f"uwaprobe{uuid.uuid4().hex[:6]}"
    made = _ip("netns", "add", probe)
    _ip("netns", "del", probe)
    if made.returncode != 0:
        return f"ip netns add failed: {made.stderr.strip()}"
    return None


@pytest.fixture
def net() -> Iterator[Netns]:
    reason = netns_unavailable()
    if reason:
        pytest.skip(f"network namespaces cannot be made here: {reason}")
    topology = Netns()
    try:
        topology.up()
    except RuntimeError as err:
        pytest.skip(f"network namespaces cannot be made here: {err}")
    try:
        yield topology
    finally:
        topology.down()


@pytest.mark.parametrize("how", ["subnet", "static_peers"])
def test_graph_across_three_namespaces_equals_the_reference(tmp_path, ros_env, net, how):
    before = {host: net.rx_bytes(host) for host in HOSTS}
    graph = Graph(tmp_path / "run", "adaptive_robust", discovery_env(ros_env, net, how),
                  STEPS, prefix=net.exec_prefix)
    shm: dict[str, set[str]] = {node: set() for node in graph.nodes}
    with graph:
        # What each process maps while the plant runs, and after (the others still
        # run then): a reader maps its writer's segment, a writer its reader's port.
        deadline = time.monotonic() + 120
        while True:
            plant_done = graph.procs["plant"].poll() is not None
            for node, proc in graph.procs.items():
                shm[node] |= shm_files(proc.pid)
            if plant_done:
                break
            assert time.monotonic() < deadline, graph.logs_tail()
            time.sleep(0.02)
        status = graph.finish()
    assert status == dict.fromkeys(status, 0), graph.logs_tail()
    if how == "subnet":
        assert shm == dict.fromkeys(shm, set()), shm
    else:
        # Plant and recorder, in one namespace, share memory as on one host (so the
        # check sees sharing where there is some); no file is shared across namespaces.
        assert shm["plant"] & shm["recorder"], shm
        for a in graph.nodes:
            for b in graph.nodes:
                if a < b and HOST_OF[a] != HOST_OF[b]:
                    assert not shm[a] & shm[b], (a, b, shm)
    assert topic_counts(graph.bag) == dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1), \
        graph.logs_tail()
    assert_bag_is_reference(graph.bag, reference("adaptive_robust", STEPS))
    # The messages went over the links: each host took in at least its topics'
    # CDR payloads (> 60 bytes a message) every step.
    received = {host: net.rx_bytes(host) - before[host] for host in HOSTS}
    assert all(n > STEPS * 60 for n in received.values()), received


def test_says_why_it_skips_without_iproute2(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert "iproute2" in netns_unavailable()


def test_says_why_it_skips_when_not_root(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: "/usr/sbin/ip")
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    assert "not root" in netns_unavailable()
