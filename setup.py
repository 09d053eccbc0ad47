"""Build of the ament_python package uw_arm (colcon, or pip into a venv)."""
from __future__ import annotations

import os
import stat
from glob import glob

from setuptools import Distribution, find_packages, setup

PACKAGE = "uw_arm"
EXECUTABLES = {
    "ocean": "uw_ocean_env.node:main",
    "plant": "uw_arm_sim.plant.node:main",
    "controller": "uw_arm_controller.node:main",
    "recorder": "uw_arm_sim.bag.recorder:main",
    "composed": "uw_arm_sim.composed:main",
    "viz": "uw_arm_sim.viz.node:main",
}
LAUNCHERS = [os.path.join("launchers", name) for name in EXECUTABLES]


# setuptools >= 80 has no setuptools.command.install_data: take whichever class it uses.
_install_data = Distribution().get_command_class("install_data")


class install_data_exec(_install_data):  # noqa: N801 (setuptools command naming)
    """install_data that leaves the lib/uw_arm launchers executable.

    install_data keeps the source file's mode, so a checkout that lost the exec bits
    (core.fileMode=false, a copy, an archive) would install launchers that
    `ros2 run` cannot start; this sets the bits whatever the source mode.
    """

    def run(self) -> None:
        super().run()
        for path in self.get_outputs():
            if os.path.dirname(path).endswith(os.path.join("lib", PACKAGE)):
                mode = os.stat(path).st_mode
                os.chmod(path, mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


def _files(pattern: str) -> list[str]:
    return sorted(glob(pattern))


data_files = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml", "requirements-ros.txt"]),
    (f"share/{PACKAGE}/config", _files("config/*.yaml")),
    (f"share/{PACKAGE}/config/arms", _files("config/arms/*.yaml") + _files("config/arms/*.urdf")),
    (f"share/{PACKAGE}/msg_defs", _files("msg_defs/*.msg") + _files("msg_defs/*.md")),
    (f"lib/{PACKAGE}", LAUNCHERS),
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["uw_ocean_env*", "uw_arm_sim*", "uw_arm_controller*"]),
    # the Fast DDS profile the nodes load (uw_arm_sim.graph.middleware)
    package_data={"uw_arm_sim.graph": ["fastdds_profile.xml", "fastdds_localhost_udp.xml"]},
    data_files=[(dest, files) for dest, files in data_files if files],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="uw_arm maintainers",
    maintainer_email="maintainer@example.com",
    description="Simulation of an undersea serial arm (the Kim and Choi paper's arm, or any arm "
    "from an arm file or a URDF) on ROS 2 Jazzy.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()]
        + ["uwarm = uw_arm_sim.cli:main"],
    },
    cmdclass={"install_data": install_data_exec},
)
