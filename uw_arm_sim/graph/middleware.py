"""The Fast DDS profile and transport a node's process takes: the project's, unless the
user chose.

Fast DDS reads the XML file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the
process creates its first participant. Before rclpy.init, :func:`choose_profile` points
that variable at a profile beside this module (their comments say what they set and
why), unless the user has named a file of their own there (or in Fast DDS 3's
``FASTDDS_DEFAULT_PROFILES_FILE``), or set ``UWARM_FASTDDS_PROFILE=off`` to run on
Fast DDS's defaults. Other middlewares ignore the variables.

The transport is UDPv4 alone, no shared memory: Fast DDS 2.14's shared memory lost one
writer process's messages for good after a reader was held for over a second
(docs/faults.md). Under LOCALHOST discovery rmw_fastrtps adds shared memory itself
whatever the profile says, so there the process gets ``fastdds_localhost_udp.xml``
(localhost discovery as rmw's, over UDPv4) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=
SYSTEM_DEFAULT``, the range under which rmw leaves the profile's transports alone; under
SUBNET (or the range unset) ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``. The user's own
``FASTDDS_BUILTIN_TRANSPORTS``, ``ROS_STATIC_PEERS`` or other range are left alone, and
``UWARM_FASTDDS_TRANSPORT=shm`` keeps rmw's choice (shared memory and UDPv4).

:func:`replaced_shm_ports` finds a shared-memory port that Fast DDS 2.14 made again
under a process that still listens on the old one (docs/faults.md).
"""
from __future__ import annotations

import os
import re
from collections.abc import MutableMapping
from pathlib import Path

#: the project's profile (package data): the writers' settings
PROFILE = Path(__file__).resolve().with_name("fastdds_profile.xml")
#: ... and the same with localhost discovery over UDPv4 alone (package data)
UDP_PROFILE = PROFILE.with_name("fastdds_localhost_udp.xml")
#: the variable Fast DDS 2.x (Jazzy) reads, and the one Fast DDS 3 reads
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: ``off``: leave Fast DDS on its defaults
SWITCH = "UWARM_FASTDDS_PROFILE"
#: ``shm``: the transports rmw_fastrtps chooses (shared memory and UDPv4); ``udp``, the
#: default: UDPv4 alone
TRANSPORT = "UWARM_FASTDDS_TRANSPORT"
RANGE, PEERS, BUILTIN = "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS", \
    "FASTDDS_BUILTIN_TRANSPORTS"
#: where Fast DDS keeps its shared-memory files on Linux
SHM_DIR = Path("/dev/shm")
#: a port's file: <domain name>_port<id> (Fast DDS 2: fastrtps_, 3: fastdds_)
_PORT = re.compile(r"fast(rtps|dds)_port\d+")


def choose_profile(env: MutableMapping[str, str] | None = None) -> str:
    """Set the profile and transport variables in ``env`` (default: this process's
    environment) unless the user chose (see the module's docstring); the node's log line
    saying what the process will load."""
    env = os.environ if env is None else env
    for name in PROFILE_VARIABLES:
        if env.get(name):
            return f"middleware profile: the user's {name}={env[name]}"
    if env.get(SWITCH, "").strip().lower() == "off":
        return f"middleware profile: Fast DDS's defaults ({SWITCH}=off)"
    line = f"middleware profile: the project's {PROFILE}"
    transport = env.get(TRANSPORT, "").strip().lower()
    if transport not in ("", "udp", "shm"):
        raise ValueError(f"{TRANSPORT}={env[TRANSPORT]!r}: expected udp or shm")
    wanted = env.get(RANGE, "").strip().upper()
    if transport == "shm":
        line += f"; transports rmw's ({TRANSPORT}=shm: shared memory and UDPv4)"
    elif env.get(BUILTIN):
        line += f"; transports the user's {BUILTIN}={env[BUILTIN]}"
    elif wanted == "LOCALHOST" and not env.get(PEERS):
        env[PROFILE_VARIABLES[0]] = str(UDP_PROFILE)
        env[RANGE] = "SYSTEM_DEFAULT"  # rmw leaves the profile's transports alone
        return (f"middleware profile: the project's {UDP_PROFILE} (localhost discovery, "
                "UDPv4 alone: no shared memory)")
    elif wanted in ("", "SUBNET"):
        env[BUILTIN] = "UDPv4"
        line += f"; {BUILTIN}=UDPv4 (no shared memory)"
    else:
        line += f"; transports rmw's ({RANGE}={env[RANGE]}"
        line += f", {PEERS} set)" if wanted == "LOCALHOST" else ")"
    env[PROFILE_VARIABLES[0]] = str(PROFILE)
    return line


def shm_mappings(maps: str, shm_dir: Path = SHM_DIR) -> list[tuple[Path, int, bool]]:
    """The Fast DDS files of ``shm_dir`` (fastrtps_* or fastdds_*: segments and ports)
    mapped in ``maps``, the text of a /proc/<pid>/maps: (path, inode, removed since)."""
    found = []
    for line in maps.splitlines():
        fields = line.split(maxsplit=5)  # address perms offset dev inode path
        if len(fields) < 6:
            continue  # anonymous
        removed = fields[5].endswith(" (deleted)")
        path = Path(fields[5].removesuffix(" (deleted)"))
        if path.parent == shm_dir and path.name.startswith(("fastrtps_", "fastdds_")):
            found.append((path, int(fields[4]), removed))
    return found


def replaced_shm_ports(maps: str | None = None, shm_dir: Path = SHM_DIR) -> list[str]:
    """The Fast DDS shared-memory ports this process maps from a removed file while a
    file of the same name exists again: made again by another process.

    Fast DDS's health check marks a port not ok when its listener has not taken for
    over a second (a process stopped or starved); the next process that finds it so
    removes the port's file and makes a new one. A listener still on the old one hears
    no writer that moved (seen with a recorder held 2 s: one process's topics missing
    from the bag from then on). ``maps``: the text of /proc/<pid>/maps (default: this
    process's, nothing where there is none).
    """
    if maps is None:
        try:
            maps = Path("/proc/self/maps").read_text()
        except OSError:
            return []
    replaced = []
    for path, inode, removed in shm_mappings(maps, shm_dir):
        if not removed or not _PORT.fullmatch(path.name) or path.name in replaced:
            continue
        try:
            if path.stat().st_ino != inode:
                replaced.append(path.name)
        except OSError:
            continue  # removed and not made again
    return replaced
