"""The layering of the packages holds (uw_arm_sim/__init__.py): every import points down.

Each module's imports, top-level and inside functions alike, are read with ast (nothing is
imported), resolved to the project's layers and checked against RULES.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env")

MODEL, GRAPH, BAG = "uw_arm_sim.model", "uw_arm_sim.graph", "uw_arm_sim.bag"
PLANT, EXPERIMENT = "uw_arm_sim.plant", "uw_arm_sim.experiment"
VIZ = "uw_arm_sim.viz"
CONTROLLER, OCEAN = "uw_arm_controller", "uw_ocean_env"
NODES = ("uw_arm_sim.plant", "uw_arm_controller.node", "uw_ocean_env.node",
         "uw_arm_sim.bag.recorder", "uw_arm_sim.bag.player", "uw_arm_sim.cli",
         "uw_arm_sim.composed", "uw_arm_sim.viz.node")
#: ROS and bag libraries: none of them in the pure core
ROS = ("rclpy", "std_msgs", "sensor_msgs", "rosgraph_msgs", "builtin_interfaces",
       "rcl_interfaces", "rosidl_runtime_py", "rosbags", "mcap", "mcap_ros2")

#: layer -> the project layers its modules may import (their own included)
RULES: dict[str, tuple[str, ...]] = {
    MODEL: (MODEL,),
    GRAPH: (MODEL, GRAPH),
    BAG: (MODEL, GRAPH, BAG),
    PLANT: (MODEL, GRAPH, PLANT),
    CONTROLLER: (MODEL, GRAPH, CONTROLLER),
    OCEAN: (MODEL, GRAPH, OCEAN),
    EXPERIMENT: (MODEL, GRAPH, BAG, EXPERIMENT, CONTROLLER, OCEAN),
    VIZ: (MODEL, GRAPH, BAG, EXPERIMENT, CONTROLLER, OCEAN, VIZ),
    "uw_arm_sim.cli": ("uw_arm_sim", CONTROLLER, OCEAN),
    "uw_arm_sim.composed": ("uw_arm_sim", CONTROLLER, OCEAN),
    "uw_arm_sim": ("uw_arm_sim",),  # the package's own __init__
}
#: the pure core: no ROS library, whatever its layer may import otherwise
PURE = (MODEL, "uw_arm_controller.law", "uw_arm_controller.nlink",
        "uw_arm_controller.law_model", "uw_ocean_env.ocean", "uw_arm_sim.plant.model",
        "uw_arm_sim.plant.supervision", "uw_arm_sim.plant.pacing", "uw_arm_sim.viz.scene",
        "uw_arm_sim.viz.markers")


def within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer_of(module: str) -> str:
    """The most specific RULES key the module is in."""
    return max((key for key in RULES if within(module, key)), key=len)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(source: str, module: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_package else module.split(".")[:-1]
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            # `from pkg import mod` imports pkg.mod where mod is a module
            out += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return out


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """What in ``source`` (the module ``module``) breaks the rules, one line each."""
    own = layer_of(module)
    bad = []
    for line, name in imported(source, module, is_package):
        if any(within(name, pkg) for pkg in PACKAGES):
            if not any(within(name, allowed) for allowed in RULES[own]):
                bad.append(f"{module}:{line} imports {name} ({own} may import "
                           f"{', '.join(RULES[own])})")
            elif own == EXPERIMENT and any(within(name, n) for n in NODES):
                bad.append(f"{module}:{line} imports the node {name}")
        if any(within(module, p) for p in PURE) and any(within(name, r) for r in ROS):
            bad.append(f"{module}:{line} imports {name} into the pure core")
    return bad


def project_modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py"))


def test_every_module_belongs_to_a_layer_and_every_subpackage_says_what_it_may_import():
    modules = project_modules()
    assert len(modules) > 30
    for path in modules:
        assert layer_of(module_name(path)) in RULES
    for init in (p for p in modules if p.name == "__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and "import" in doc.lower(), f"{init}: no docstring saying what it may import"


def test_imports_point_only_down_the_layers():
    bad = [v for path in project_modules()
           for v in violations(path.read_text(), module_name(path), path.name == "__init__.py")]
    assert bad == []


@pytest.mark.parametrize(("module", "source", "expected"), [
    ("uw_arm_sim.model.dynamics", "from uw_arm_sim.graph import topics\n", "imports"),
    ("uw_arm_sim.model.arm", "def f():\n    import rclpy\n", "pure core"),
    ("uw_arm_controller.nlink", "from uw_ocean_env.ocean import OceanParams\n", "imports"),
    ("uw_ocean_env.node", "from uw_arm_controller import law\n", "imports"),
    ("uw_arm_sim.graph.qos", "from ..experiment import scenario\n", "imports"),
    ("uw_arm_sim.experiment.sweep", "from uw_arm_controller.node import main\n", "node"),
    ("uw_arm_sim.bag.bagio", "from uw_arm_sim.plant import node\n", "imports"),
])
def test_the_checker_catches_each_kind_of_breach(module, source, expected):
    (found,) = violations(source, module)
    assert expected in found


def test_the_checker_passes_what_the_rules_allow():
    assert violations("from uw_arm_sim.model import arm\nimport numpy\n",
                      "uw_arm_controller.nlink") == []
    assert violations("from . import topics\n", "uw_arm_sim.graph.qos") == []
    assert violations("from uw_arm_controller import law\nfrom uw_ocean_env import ocean\n",
                      "uw_arm_sim.experiment.sweep") == []
