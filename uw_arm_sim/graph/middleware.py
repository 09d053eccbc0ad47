"""The Fast DDS profile a node's process loads: the project's, unless the user gives one.

Fast DDS reads the XML file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the
process creates its first participant. Before rclpy.init, :func:`choose_profile` points
that variable at ``fastdds_profile.xml`` beside this module (its comments say what it
sets and why), unless the user has named a file of their own there (or in Fast DDS 3's
``FASTDDS_DEFAULT_PROFILES_FILE``), or set ``UWARM_FASTDDS_PROFILE=off`` to run on
Fast DDS's defaults. Other middlewares ignore the variable.
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: the project's profile (package data)
PROFILE = Path(__file__).resolve().with_name("fastdds_profile.xml")
#: the variable Fast DDS 2.x (Jazzy) reads, and the one Fast DDS 3 reads
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: ``off``: leave Fast DDS on its defaults
SWITCH = "UWARM_FASTDDS_PROFILE"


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
