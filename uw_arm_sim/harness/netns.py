"""Network namespaces joined by veth links to a bridge (``ip netns``): the graph's nodes
as on three hosts, for test/test_netns.py and benchmarks/netns.py (as root).

:class:`Netns` makes and removes the topology; :func:`discovery_env` is the nodes'
environment for discovery across it; :func:`shm_files` the Fast DDS shared-memory files
a process group maps; :func:`netns_unavailable` why namespaces cannot be made here.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import uuid
from pathlib import Path

from uw_arm_sim.graph import middleware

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
