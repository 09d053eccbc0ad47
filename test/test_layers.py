"""The layering of the packages holds (uw_arm_sim/__init__.py): every import points down.

Each module's imports, top-level and inside functions alike, are read with ast (nothing is
imported), resolved to the project's layers and checked against RULES; no module imports
itself through others (a file circle), and neither the package nor the benchmarks import
test/. Modules stay within MAX_MODULE_LINES and functions within MAX_FUNCTION_LINES, but
for today's exceptions, named in LONG_MODULES and LONG_FUNCTIONS: lists that may only
shrink (an entry back within its limit fails until it is struck off).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env")

MODEL, GRAPH, BAG = "uw_arm_sim.model", "uw_arm_sim.graph", "uw_arm_sim.bag"
PLANT, EXPERIMENT = "uw_arm_sim.plant", "uw_arm_sim.experiment"
VIZ, HARNESS = "uw_arm_sim.viz", "uw_arm_sim.harness"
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
    HARNESS: (MODEL, GRAPH, BAG, EXPERIMENT, HARNESS),  # it starts the nodes as processes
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
            elif own in (EXPERIMENT, HARNESS) and any(within(name, n) for n in NODES):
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
    ("uw_arm_sim.harness.lockstep", "from uw_arm_sim.plant.node import main\n", "node"),
    ("uw_arm_sim.graph.runtime", "from uw_arm_sim.harness import processes\n", "imports"),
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


# -- file circles ------------------------------------------------------------------------

TEST_DIR = REPO / "test"


def import_graph(sources: dict[str, tuple[str, bool]]) -> dict[str, set[str]]:
    """module -> the project modules it imports (a package's __init__ counts as none of
    them: it is a docstring), from module -> (source, is_package)."""
    modules = {m for m, (_, is_package) in sources.items() if not is_package}
    graph: dict[str, set[str]] = {}
    for module, (source, is_package) in sources.items():
        targets = set()
        for _, name in imported(source, module, is_package):
            while name and name not in sources:  # `from mod import function`: mod
                name = name.rpartition(".")[0]
            if name in modules and name != module:
                targets.add(name)
        graph[module] = targets
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected set of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def project_sources() -> dict[str, tuple[str, bool]]:
    return {module_name(p): (p.read_text(), p.name == "__init__.py") for p in project_modules()}


def test_no_module_imports_itself_through_others():
    assert circles(import_graph(project_sources())) == []


def test_the_circle_check_finds_a_circle_at_any_depth():
    sources = {
        "uw_arm_sim.model": ("", True),
        "uw_arm_sim.model.a": ("from uw_arm_sim.model import b\n", False),
        "uw_arm_sim.model.b": ("def f():\n    from .c import g\n", False),
        "uw_arm_sim.model.c": ("from uw_arm_sim.model.a import h\n", False),
        "uw_arm_sim.model.d": ("from uw_arm_sim.model import a\n", False),
    }
    assert circles(import_graph(sources)) == [
        ["uw_arm_sim.model.a", "uw_arm_sim.model.b", "uw_arm_sim.model.c"]]
    del sources["uw_arm_sim.model.c"]
    assert circles(import_graph(sources)) == []


# -- nothing imports test/ ---------------------------------------------------------------


def reaches_into_tests(source: str) -> list[str]:
    """What in ``source`` reaches into test/: an import of one of its modules, or test/
    put on sys.path."""
    names = {p.stem for p in TEST_DIR.glob("*.py")}
    bad = [f"{line}: imports {name}" for line, name in imported(source, "benchmark", False)
           if name.split(".")[0] in names]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and "sys.path" in ast.unparse(node.func) \
                and '"test"' in ast.unparse(node).replace("'", '"'):
            bad.append(f"{node.lineno}: puts test/ on sys.path")
    return bad


def test_neither_the_package_nor_the_benchmarks_import_the_tests():
    paths = [*project_modules(), *sorted((REPO / "benchmarks").glob("*.py"))]
    bad = [f"{p.relative_to(REPO)}:{v}" for p in paths
           for v in reaches_into_tests(p.read_text())]
    assert bad == []


def test_the_test_import_check_finds_both_ways_in():
    assert reaches_into_tests("from graph_harness import Graph\n") == [
        "1: imports graph_harness.Graph"]
    assert reaches_into_tests('import sys\nsys.path.insert(0, str(REPO / "test"))\n') == [
        "2: puts test/ on sys.path"]
    assert reaches_into_tests("from uw_arm_sim.harness.lockstep import Graph\n") == []


# -- sizes -------------------------------------------------------------------------------

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60
#: Today's modules over MAX_MODULE_LINES. Only ever strike one off: no new entry.
LONG_MODULES = frozenset({
    "uw_arm_sim/bag/bagio.py",
    "uw_arm_sim/bag/integrity.py",
    "uw_arm_sim/bag/recorder.py",
    "uw_arm_sim/cli.py",
    "uw_arm_sim/model/kernels.py",
    "uw_arm_sim/plant/node.py",
    "uw_arm_controller/nlink.py",
})
#: Today's functions over MAX_FUNCTION_LINES (path:qualified name). Only ever strike one off.
LONG_FUNCTIONS = frozenset({
    "uw_arm_sim/bag/bagio.py:bag_arrays",
    "uw_arm_sim/bag/integrity.py:scan",
    "uw_arm_sim/bag/recorder.py:Recorder.__init__",
    "uw_arm_sim/composed.py:main",
    "uw_arm_sim/model/arm.py:model_from_description",
    "uw_arm_sim/model/kernels.py:_frames",
    "uw_arm_sim/model/kernels.py:_joint_acceleration",
    "uw_arm_sim/model/kernels.py:_regressor_one",
    "uw_arm_sim/model/kernels.py:control",
    "uw_arm_sim/model/paper_kernels.py:closed_loop_step",
    "uw_arm_sim/model/urdf.py:description_from_urdf",
    "uw_arm_sim/plant/node.py:PlantNode.__init__",
    "uw_arm_controller/nlink.py:default_gains",
    "uw_arm_controller/node.py:ControllerNode.__init__",
})


def function_lengths(source: str) -> dict[str, int]:
    """Qualified name (Class.method, outer.inner) -> lines, decorators not counted."""
    out: dict[str, int] = {}

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                out[prefix + child.name] = child.end_lineno - child.lineno + 1  # type: ignore
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")

    walk(ast.parse(source), "")
    return out


def sizes() -> tuple[dict[str, int], dict[str, int]]:
    """Every project module's lines (by path) and every function's (path:name)."""
    modules, functions = {}, {}
    for path in project_modules():
        source, where = path.read_text(), str(path.relative_to(REPO))
        modules[where] = len(source.splitlines())
        functions.update({f"{where}:{name}": n for name, n in function_lengths(source).items()})
    return modules, functions


def test_modules_and_functions_stay_short_but_for_todays_named_exceptions():
    modules, functions = sizes()
    long_modules = {m for m, n in modules.items() if n > MAX_MODULE_LINES}
    long_functions = {f for f, n in functions.items() if n > MAX_FUNCTION_LINES}
    assert sorted(long_modules - LONG_MODULES) == [], f"over {MAX_MODULE_LINES} lines"
    assert sorted(long_functions - LONG_FUNCTIONS) == [], f"over {MAX_FUNCTION_LINES} lines"
    # an exception that is one no longer leaves the list, so that it cannot come back
    assert sorted(LONG_MODULES - long_modules) == [], "within the limit now: strike it off"
    assert sorted(LONG_FUNCTIONS - long_functions) == [], "within the limit now: strike it off"


def test_function_lengths_count_methods_and_inner_functions():
    source = "class A:\n    def f(self):\n        def g():\n            pass\n        return g\n"
    assert function_lengths(source) == {"A.f": 4, "A.f.g": 2}
