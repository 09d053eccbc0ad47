"""The Fast DDS profile a node's process loads: the project's, unless the user gives one.

Fast DDS reads the XML file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the
process creates its first participant. Before rclpy.init, :func:`choose_profile` points
that variable at ``fastdds_profile.xml`` beside this module (its comments say what it
sets and why), unless the user has named a file of their own there (or in Fast DDS 3's
``FASTDDS_DEFAULT_PROFILES_FILE``), or set ``UWARM_FASTDDS_PROFILE=off`` to run on
Fast DDS's defaults. Other middlewares ignore the variable.

:func:`replaced_shm_ports` finds a shared-memory port that Fast DDS 2.14 made again
under a process that still listens on the old one (docs/faults.md).
"""
from __future__ import annotations

import os
import re
from collections.abc import MutableMapping
from pathlib import Path

#: the project's profile (package data)
PROFILE = Path(__file__).resolve().with_name("fastdds_profile.xml")
#: the variable Fast DDS 2.x (Jazzy) reads, and the one Fast DDS 3 reads
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: ``off``: leave Fast DDS on its defaults
SWITCH = "UWARM_FASTDDS_PROFILE"
#: where Fast DDS keeps its shared-memory files on Linux
SHM_DIR = Path("/dev/shm")
#: a port's file: <domain name>_port<id> (Fast DDS 2: fastrtps_, 3: fastdds_)
_PORT = re.compile(r"fast(rtps|dds)_port\d+")


def choose_profile(env: MutableMapping[str, str] | None = None) -> str:
    """Set the profile variable in ``env`` (default: this process's environment) unless
    the user chose; the node's log line saying what the process will load."""
    env = os.environ if env is None else env
    for name in PROFILE_VARIABLES:
        if env.get(name):
            return f"middleware profile: the user's {name}={env[name]}"
    if env.get(SWITCH, "").strip().lower() == "off":
        return f"middleware profile: Fast DDS's defaults ({SWITCH}=off)"
    env[PROFILE_VARIABLES[0]] = str(PROFILE)
    return f"middleware profile: the project's {PROFILE}"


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
