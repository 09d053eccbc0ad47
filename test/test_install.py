"""The installed layout of the uw_arm package in the environment running the tests.

test.sh reinstalls the package into .venv before pytest, so these check what
`ros2 run uw_arm <exe>` and the ament index would see under sys.prefix.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

PREFIX = Path(sys.prefix)
SHARE = PREFIX / "share" / "uw_arm"
LIB = PREFIX / "lib" / "uw_arm"

LAUNCHERS = {
    "ocean": "uw_ocean_env.node",
    "plant": "uw_arm_sim.plant.node",
    "controller": "uw_arm_controller.node",
    "recorder": "uw_arm_sim.bag.recorder",
}

EXEC_DEPENDS = {
    "rclpy",
    "std_msgs",
    "sensor_msgs",
    "rosgraph_msgs",
    "rcl_interfaces",
    "python3-numpy",
    "python3-scipy",
    "python3-yaml",
    "python3-matplotlib",
}


def test_ament_index_marker_installed() -> None:
    marker = PREFIX / "share" / "ament_index" / "resource_index" / "packages" / "uw_arm"
    assert marker.is_file(), marker


def test_package_xml_installed_and_format_3() -> None:
    path = SHARE / "package.xml"
    assert path.is_file(), path
    root = ET.parse(path).getroot()
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == "uw_arm"
    assert root.findtext("version") == "0.1.0"
    assert root.findtext("license") == "Apache-2.0"
    assert {e.text for e in root.findall("exec_depend")} >= EXEC_DEPENDS
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}
    assert root.findtext("export/build_type") == "ament_python"


def test_installed_package_xml_matches_tree() -> None:
    tree = Path(__file__).resolve().parents[1] / "package.xml"
    assert (SHARE / "package.xml").read_bytes() == tree.read_bytes()


@pytest.mark.parametrize("name", sorted(LAUNCHERS))
def test_launcher_installed_and_executable(name: str) -> None:
    path = LIB / name
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f"{path} is not executable"
    text = path.read_text()
    assert text.startswith("#!/bin/sh\n")
    assert f"from {LAUNCHERS[name]} import main" in text
    # the venv's interpreter, <prefix>/lib/uw_arm/../../bin/python, with python3 as fallback
    assert '"$here/../../bin/python"' in text
    assert (LIB / ".." / ".." / "bin" / "python").resolve() == Path(sys.executable).resolve()


@pytest.mark.parametrize("name", [*sorted(LAUNCHERS), "uwarm"])
def test_console_script_installed(name: str) -> None:
    path = PREFIX / "bin" / name
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f"{path} is not executable"


def test_fastdds_profile_installed_beside_its_module() -> None:
    """The nodes of an install load the profile next to the installed middleware module."""
    purelib = Path(sysconfig.get_paths()["purelib"])
    installed = purelib / "uw_arm_sim" / "graph" / "fastdds_profile.xml"
    tree = Path(__file__).resolve().parents[1] / "uw_arm_sim" / "graph" / "fastdds_profile.xml"
    assert installed.is_file(), installed
    assert installed.read_bytes() == tree.read_bytes()


def test_installed_modules_keep_their_sources_mtime() -> None:
    """setup_venv.sh dates each installed module as its source: numba keys its cache of a
    module's compiled kernels by the file's mtime and size, so a reinstall recompiles only
    the kernels of a file that changed."""
    from importlib.metadata import distribution

    tree = Path(__file__).resolve().parents[1]
    dist = distribution("uw_arm")
    checked = 0
    for path in dist.files or ():
        source = tree / str(path)
        if path.suffix != ".py" or path.parts[0] not in ("uw_arm_sim", "uw_arm_controller",
                                                         "uw_ocean_env"):
            continue
        installed = Path(str(dist.locate_file(path)))
        if not source.is_file() or source.read_bytes() != installed.read_bytes():
            continue  # edited since the install: the next setup_venv.sh installs it again
        assert installed.stat().st_mtime_ns == source.stat().st_mtime_ns, path
        checked += 1
    assert checked > 50


def test_compiled_kernels_are_cached_beside_their_module() -> None:
    """numba's cache of the kernels (cache=True) is where the next process finds it."""
    from uw_arm_sim.model import kernels, paper_kernels

    kernels.warm_up()  # compiles or loads every kernel, paper_kernels' too
    for module in (kernels, paper_kernels):
        cache = Path(module.__file__).parent / "__pycache__"
        stem = Path(module.__file__).stem
        assert list(cache.glob(f"{stem}.*.nbi")) and list(cache.glob(f"{stem}.*.nbc")), cache


@pytest.mark.process
def test_setup_skips_the_install_when_nothing_changed() -> None:
    """Sourcing setup_venv.sh again installs nothing while the tree is what was installed."""
    from importlib.metadata import distribution

    tree = Path(__file__).resolve().parents[1]
    dist = distribution("uw_arm")
    for path in dist.files or ():
        if path.parts[0] in ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env") \
                and "__pycache__" not in path.parts:
            source = tree / str(path)
            if not source.is_file() \
                    or source.read_bytes() != Path(str(dist.locate_file(path))).read_bytes():
                pytest.skip(f"{path} changed since the install (the next setup installs it)")
    out = subprocess.run(["bash", "-c", "source scripts/setup_venv.sh"], cwd=tree,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "[setup] requirements: unchanged, skipped" in out.stderr, out.stderr
    assert "[setup] package: uw_arm unchanged since its install, skipped" in out.stderr, \
        out.stderr
