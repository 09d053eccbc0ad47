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
    "composed": "uw_arm_sim.composed",
    "viz": "uw_arm_sim.viz.node",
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
    # the installed package, not a source tree in the current directory; $UW_ARM_PYTHON
    assert '"$py" -P -c' in text and "UW_ARM_PYTHON" in text and "has no module" in text
    assert (LIB / ".." / ".." / "bin" / "python").resolve() == Path(sys.executable).resolve()


@pytest.mark.parametrize("name", [*sorted(LAUNCHERS), "uwarm"])
def test_console_script_installed(name: str) -> None:
    path = PREFIX / "bin" / name
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f"{path} is not executable"


@pytest.mark.parametrize("name", ["fastdds_profile.xml", "fastdds_localhost_udp.xml"])
def test_fastdds_profile_installed_beside_its_module(name: str) -> None:
    """The nodes of an install load the profiles next to the installed middleware module."""
    purelib = Path(sysconfig.get_paths()["purelib"])
    installed = purelib / "uw_arm_sim" / "graph" / name
    tree = Path(__file__).resolve().parents[1] / "uw_arm_sim" / "graph" / name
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
    from uw_arm_sim.model import kernels, paper_kernels, warm_up

    warm_up.every_kernel()  # compiles or loads every kernel, paper_kernels' too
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


@pytest.mark.process
@pytest.mark.timeout(600)
def test_a_colcon_workspace_builds_and_runs_the_package(tmp_path, ros_env) -> None:
    """As a ROS user builds it: the package's files in <ws>/src/uw_arm, ``colcon build``
    (colcon from PyPI, run by this venv's Python), then from the sourced install the
    executables `ros2 run` starts (<install>/uw_arm/lib/uw_arm/...): ``plant --help`` and
    a 300-step ``composed`` run, each running the install's modules, none the tree's."""
    tree = Path(__file__).resolve().parents[1]
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=tree,
                           capture_output=True, text=True, check=True).stdout.split()
    src = tmp_path / "src" / "uw_arm"
    for name in files:
        if name.startswith(("test/", "benchmarks/", "docs/")) or not (tree / name).is_file():
            continue
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        (src / name).write_bytes((tree / name).read_bytes())
    (src / "run.sh").chmod(0o755)
    build = subprocess.run(
        [PREFIX / "bin" / "colcon", "build", "--base-paths", "src", "--build-base", "build",
         "--install-base", "install"], cwd=tmp_path, env=ros_env, capture_output=True,
        text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    lib = tmp_path / "install" / "uw_arm" / "lib" / "uw_arm"
    for name in ("plant", "controller", "ocean", "recorder", "composed"):
        assert (lib / name).read_text().startswith("#!/bin/sh\n"), name  # the launchers

    # The sourced install, this venv's Python first on PATH (it has the dependencies), run
    # from the repo root: the install's modules all the same.
    env = {**ros_env, "PATH": f"{PREFIX / 'bin'}{os.pathsep}{ros_env.get('PATH', '')}"}

    def sourced(command: str, **kw) -> subprocess.CompletedProcess:
        return subprocess.run(["sh", "-c", f". {tmp_path}/install/setup.sh && {command}"],
                              cwd=tree, env=env, capture_output=True, text=True, **kw)

    where = sourced(f"{lib}/plant --help >/dev/null && python3 -P -c "
                    "'import uw_arm_sim; print(uw_arm_sim.__file__)'", timeout=120)
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(tmp_path / "install"), where.stdout
    helped = sourced(f"{lib}/plant --help", timeout=120)
    assert helped.returncode == 0, helped.stderr
    assert helped.stdout.startswith("usage: plant") and "min_subscriptions" in helped.stdout

    bag = tmp_path / "run"
    ran = sourced(f"{lib}/composed --ros-args --params-file {tree}/config/paper_case.yaml "
                  f"-p plant:steps:=300 -p recorder:bag_path:={bag}", timeout=300)
    assert ran.returncode == 0, ran.stdout[-3000:] + ran.stderr[-3000:]
    assert "finished at step 300" in ran.stdout + ran.stderr
    from uw_arm_sim.bag import bagio
    from uw_arm_sim.graph import topics

    counts = {t["name"]: t["count"] for t in bagio.bag_info(bag)["topics"]}
    assert {t: counts.get(t) for t in topics.GRAPH_TOPICS} == dict.fromkeys(
        topics.GRAPH_TOPICS, 301)


def test_every_launcher_is_checked_here() -> None:
    tree = Path(__file__).resolve().parents[1]
    assert sorted(p.name for p in (tree / "launchers").iterdir()) == sorted(LAUNCHERS)
