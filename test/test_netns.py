"""Across hosts: the nodes in three network namespaces joined by veth links, still in lockstep.

Each of plant (with the recorder beside it), ocean and controller runs in a
network namespace of its own, made with ``ip netns`` (``uw_arm_sim.harness.netns``): a
veth pair from each to a bridge in a fourth namespace, addresses 10.231.0.1-3/24 that exist only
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

import os
import shutil
import time
from collections.abc import Iterator

import pytest
from graph_harness import assert_bag_is_reference

from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import Graph, reference, topic_counts
from uw_arm_sim.harness.netns import (
    HOST_OF,
    HOSTS,
    Netns,
    discovery_env,
    netns_unavailable,
    shm_files,
)

pytestmark = pytest.mark.process

STEPS = 300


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
