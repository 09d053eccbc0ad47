"""What the README and the docs cite exists, and the README's graph is the code's.

Every repo path, module (``uw_arm_sim.x.y``, ``nlink.default_gains``), ``python -m``
module, ``uwarm VERB --flag``, ``ros2 run uw_arm EXE``, ``./run.sh SCENARIO`` and
benchmark flag that README.md, docs/*.md and msg_defs/CONTRACT.md cite exists; and the
README's topic table and QoS statement are uw_arm_sim/graph/topics.py's and qos_policy.py's.

Pure: no rclpy. Modules are found with importlib.util.find_spec (which imports packages,
whose __init__ is a docstring, never a module), and their names are read from their
source.
"""
from __future__ import annotations

import argparse
import ast
import functools
import importlib.util
import re
from pathlib import Path

import pytest

from uw_arm_sim.graph import qos_policy, topics

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = [README, *sorted((REPO / "docs").glob("*.md")), REPO / "msg_defs" / "CONTRACT.md"]
PACKAGES = ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env")
#: first components of a path that is in the repository
TRACKED = ("uw_arm_sim", "uw_arm_controller", "uw_ocean_env", "config", "docs", "msg_defs",
           "test", "benchmarks", "scripts", "launchers", "resource")
TOP_FILES = ("run.sh", "test.sh", "pyproject.toml", "package.xml", "setup.py", "setup.cfg",
             "requirements.txt", "README.md")
#: a dotted word ending so is a file name, not a module's attribute
EXTENSIONS = {"py", "md", "yaml", "yml", "xml", "urdf", "png", "csv", "mcap", "msg", "txt",
              "toml", "sh", "cfg", "prof", "log", "orig", "json", "gif"}

FENCE = re.compile(r"^[ \t]*```[^\n]*\n(.*?)^[ \t]*```", re.S | re.M)
SPAN = re.compile(r"`([^`\n]+)`")
LINK = re.compile(r"\]\(([^)\s]+)\)")
PATH = re.compile(r"(?<![\w/.<>-])((?:\./)?[\w.-]+(?:/[\w.<>*-]*)*)")
FQ_MODULE = re.compile(rf"(?<![\w.])((?:{'|'.join(PACKAGES)})(?:\.[A-Za-z_]\w*)+)")
FROM_IMPORT = re.compile(rf"from\s+((?:{'|'.join(PACKAGES)})[\w.]*)\s+import\s+([\w, ]+)")
SHORT_REF = re.compile(r"(?<![\w./-])([a-z_]\w*(?:\.[A-Za-z_]\w*)+)")
PYTHON_M = re.compile(r"python3?\s+-m\s+([\w.]+)")
UWARM = re.compile(r"(?<![\w/.-])uwarm\s+([a-z][\w-]*)([^\n|;&>`]*)")
ROS2_RUN = re.compile(r"ros2 run uw_arm\s+(\w+)")
LAUNCHER = re.compile(r"\.venv/lib/uw_arm/(\w+)")
RUN_SH = re.compile(r"\./run\.sh\s+([^\s`#]+)")
BENCHMARK = re.compile(r"benchmarks/(\w+)\.py([^\n|;&>`#]*)")
FLAG = re.compile(r"(?<!\S)(--?[A-Za-z][\w-]*)")


def code_of(text: str) -> list[str]:
    """The fenced blocks and inline code spans of a markdown text."""
    blocks = FENCE.findall(text)
    return blocks + SPAN.findall(FENCE.sub("", text))


# --- paths -------------------------------------------------------------------------------


def path_problems(text: str, base: Path) -> list[str]:
    """Repo paths cited in ``text`` (a file in ``base``) that do not exist."""
    out = []
    for target in LINK.findall(text):
        target = target.split("#", 1)[0]
        if target and not re.match(r"[a-z]+:", target) and not (base / target).exists():
            out.append(f"link {target}")
    for token in PATH.findall(LINK.sub("]()", text)):
        token = token.rstrip(".").removeprefix("./")
        launcher = LAUNCHER.fullmatch(token)
        if launcher:
            if not (REPO / "launchers" / launcher[1]).exists():
                out.append(f"executable {token} (no launchers/{launcher[1]})")
            continue
        first = token.split("/", 1)[0]
        if token in TOP_FILES or (first in TRACKED and "/" in token):
            if any(c in token for c in "<>") or re.search(r"/[A-Z_]+(?:\.|/|$)", token):
                continue  # a template: config/<name>.yaml, config/NAME.yaml
            found = list(REPO.glob(token)) if "*" in token else [REPO / token]
            if not any(p.exists() for p in found):
                out.append(f"path {token}")
    return out


# --- modules and their names -------------------------------------------------------------


@functools.cache
def module_names(origin: str) -> dict[str, set[str]]:
    """Top-level names of a module's source -> the names in each class body."""
    out: dict[str, set[str]] = {}
    for node in ast.parse(Path(origin).read_text()).body:
        if isinstance(node, ast.ClassDef):
            members = set()
            for item in ast.walk(node):
                if isinstance(item, ast.FunctionDef | ast.AsyncFunctionDef):
                    members.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    members.add(item.target.id)
                elif isinstance(item, ast.Assign):
                    members |= {t.id for t in item.targets if isinstance(t, ast.Name)}
            out[node.name] = members
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            out[node.name] = set()
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                out.update((n.id, set()) for n in ast.walk(target) if isinstance(n, ast.Name))
        elif isinstance(node, ast.Import | ast.ImportFrom):
            out.update(((a.asname or a.name).split(".")[0], set()) for a in node.names)
    return out


@functools.cache
def resolves(dotted: str) -> bool:
    """``dotted`` is a module of the project, or a name (and a member of it) in one."""
    parts = dotted.split(".")
    spec = None
    for i in range(1, len(parts) + 1):
        if spec is not None and spec.submodule_search_locations is None:
            break  # a module: the rest are names in it
        try:
            found = importlib.util.find_spec(".".join(parts[:i]))
        except (ImportError, ValueError):
            found = None
        if found is None:
            break
        spec, used = found, i
    if spec is None or spec.origin is None:
        return False
    rest = parts[used:]
    if not rest:
        return True
    names = module_names(spec.origin)
    if rest[0] not in names:
        return False
    return len(rest) == 1 or not names[rest[0]] or rest[1] in names[rest[0]]


@functools.cache
def short_names() -> dict[str, list[str]]:
    """A module's last name (``nlink``) -> the project's modules of that name."""
    out: dict[str, list[str]] = {}
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            parts = path.relative_to(REPO).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out.setdefault(name.rsplit(".", 1)[-1], []).append(name)
    return out


def module_problems(text: str) -> list[str]:
    """Modules and names of the project cited in ``text`` that do not exist."""
    out = [f"module {ref}" for ref in FQ_MODULE.findall(text) if not resolves(ref)]
    for block in FENCE.findall(text):  # its own names: what it imports from the project
        imported = {}
        for module, names in FROM_IMPORT.findall(block):
            for name in filter(None, re.split(r"[,\s]+", names)):
                imported[name] = f"{module}.{name}"
                if not resolves(imported[name]):
                    out.append(f"from {module} import {name}")
        out += [f"name {ref}" for ref in SHORT_REF.findall(block)
                if ref.split(".")[0] in imported
                and not resolves(".".join([imported[ref.split(".")[0]], *ref.split(".")[1:]]))]
    for ref in SHORT_REF.findall(" ".join(SPAN.findall(FENCE.sub("", text)))):
        first, *rest = ref.split(".")
        if first in PACKAGES or first not in short_names() or rest[-1] in EXTENSIONS:
            continue
        if not any(resolves(".".join([full, *rest])) for full in short_names()[first]):
            out.append(f"name {ref}")
    return out


# --- commands ----------------------------------------------------------------------------


@functools.cache
def uwarm_verbs() -> dict[str, set[str]]:
    """uwarm's verbs -> their option strings, from the CLI's own parser."""
    from uw_arm_sim.cli import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return {verb: {s for a in parser._actions for s in a.option_strings}
            for verb, parser in sub.choices.items()}


@functools.cache
def benchmark_flags(name: str) -> set[str] | None:
    """The flags a benchmark's argparse declares (read from its source), None if no such."""
    path = REPO / "benchmarks" / f"{name}.py"
    if not path.exists():
        return None
    flags = {"-h", "--help"}
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument":
            flags |= {a.value for a in node.args if isinstance(a, ast.Constant)
                      and isinstance(a.value, str) and a.value.startswith("-")}
    return flags


def flags_in(rest: str) -> list[str]:
    """The options of one command's arguments, up to a comment or ``--ros-args``."""
    rest = rest.split(" #", 1)[0].split("--ros-args", 1)[0]
    return [flag.split("=", 1)[0] for flag in FLAG.findall(rest)]


def command_problems(text: str) -> list[str]:
    """Commands cited in the code of ``text`` that do not exist as written."""
    out = []
    for code in code_of(text):
        out += [f"python -m {m}" for m in PYTHON_M.findall(code)
                if importlib.util.find_spec(m.split(".")[0]) is None
                or (m.split(".")[0] in PACKAGES and not resolves(m))]
        for verb, rest in UWARM.findall(code):
            if verb not in uwarm_verbs():
                out.append(f"uwarm {verb} (verbs: {', '.join(sorted(uwarm_verbs()))})")
                continue
            out += [f"uwarm {verb} {flag}" for flag in flags_in(rest)
                    if flag not in uwarm_verbs()[verb]]
        out += [f"ros2 run uw_arm {exe} (no launchers/{exe})" for exe in ROS2_RUN.findall(code)
                if not (REPO / "launchers" / exe).exists()]
        for arg in RUN_SH.findall(code):
            if arg.startswith("-"):
                # the options of run.sh's own `case`: `--name)` patterns
                options = {"-h", *re.findall(r"^\s+(?:-h \| )?(--[a-z-]+)\)",
                                             (REPO / "run.sh").read_text(), re.MULTILINE)}
                if arg not in options:
                    out.append(f"./run.sh {arg}")
            elif re.fullmatch(r"[a-z]\w*", arg) and not (REPO / "config" / f"{arg}.yaml").exists():
                out.append(f"./run.sh {arg} (no config/{arg}.yaml)")
        for name, rest in BENCHMARK.findall(code):
            flags = benchmark_flags(name)
            if flags is None:
                out.append(f"benchmarks/{name}.py")
            else:
                out += [f"benchmarks/{name}.py {f}" for f in flags_in(rest) if f not in flags]
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_path_a_doc_cites_exists(doc: Path) -> None:
    assert path_problems(doc.read_text(), doc.parent) == []


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_module_and_name_a_doc_cites_exists(doc: Path) -> None:
    assert module_problems(doc.read_text()) == []


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_command_a_doc_gives_exists(doc: Path) -> None:
    assert command_problems(doc.read_text()) == []


def test_the_checks_find_what_does_not_exist() -> None:
    bad = ("See [x](docs/nope.md), `uw_arm_sim/graph/nope.py`, `config/arms/nope.yaml`,\n"
           "`uw_arm_sim.graph.nope`, `uw_arm_sim.model.arm_files.nope`, `nlink.nope`.\n"
           "```sh\nuwarm nope BAG\nuwarm echo /x --nope\npython -m uw_arm_sim.nope\n"
           "ros2 run uw_arm nope\n./run.sh nope\nbenchmarks/lockstep.py --nope\n```\n")
    assert path_problems(bad, REPO) == ["link docs/nope.md", "path uw_arm_sim/graph/nope.py",
                                        "path config/arms/nope.yaml"]
    assert module_problems(bad) == ["module uw_arm_sim.graph.nope",
                                    "module uw_arm_sim.model.arm_files.nope",
                                    "module uw_arm_sim.nope", "name nlink.nope"]
    problems = command_problems(bad)
    assert [p.split(" (")[0] for p in problems] == [
        "python -m uw_arm_sim.nope", "uwarm nope", "uwarm echo --nope", "ros2 run uw_arm nope",
        "./run.sh nope", "benchmarks/lockstep.py --nope"]
    good = ("`uw_arm_sim/graph/qos.py`, `uw_arm_sim.model.arm_files.speed_bound`,\n"
            "`nlink.default_gains`, `ocean.CurrentProcess.value`, `config/<name>.yaml`.\n"
            "```sh\nuwarm echo /x --count 3 --qos-depth 10\n./run.sh three_link\n```\n")
    assert (path_problems(good, REPO), module_problems(good), command_problems(good)) \
        == ([], [], [])


# --- the README's topic table and QoS ----------------------------------------------------

def qos_text(policy: qos_policy.QosPolicy) -> str:
    """A policy as the README writes it: "reliable, volatile, keep last 10000"."""
    return (f"{'reliable' if policy.reliable else 'best effort'}, "
            f"{'transient local' if policy.transient_local else 'volatile'}, "
            f"keep last {policy.depth}")


def normal(text: str) -> str:
    return re.sub(r"(?<=\d),(?=\d)", "", text.strip().strip("`").lower().replace("-", " "))


def readme_topic_table() -> list[dict[str, str]]:
    """The rows of the README's table whose header starts "| topic | type |"."""
    lines = README.read_text().splitlines()
    (start,) = [i for i, line in enumerate(lines) if re.match(r"\|\s*topic\s*\|\s*type\s*\|",
                                                                 line)]
    header = [c.strip().lower() for c in lines[start].strip("|").split("|")]
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append(dict(zip(header, (c.strip() for c in line.strip("|").split("|")),
                             strict=True)))
    return rows


def test_the_readme_topic_table_is_the_topic_contract_in_code() -> None:
    rows = {normal(row["topic"]): row for row in readme_topic_table()}
    contract = {**topics.GRAPH_TOPICS, **topics.LATCHED_TOPICS}
    assert sorted(rows) == sorted(contract)
    for topic, msgtype in contract.items():
        row = rows[topic]
        assert normal(row["type"]) == normal(msgtype), topic
        assert normal(row["qos"]) == normal(qos_text(qos_policy.offered(topic))), topic


def test_the_readme_states_the_graph_qos() -> None:
    text = " ".join(README.read_text().split())
    graph = re.search(r"per-step topics are (\w+) and ([\w -]+?), keep last with depth "
                      r"([\d,]+)", text)
    assert graph, "the README's sentence on the per-step topics' QoS"
    per_step = qos_policy.offered(topics.JOINT_STATES)
    assert normal(f"{graph[1]}, {graph[2]}, keep last {graph[3]}") == normal(
        qos_text(per_step))
    peer = re.search(r"at depth (\d+) \(`uw_arm_sim\.graph\.qos\.peer_qos`, (\w+), ([\w -]+)\)",
                     text)
    assert peer, "the README's sentence on the controller's /joint_states reader"
    assert normal(f"{peer[2]}, {peer[3]}, keep last {peer[1]}") == normal(
        qos_text(qos_policy.PEER))


def test_the_readme_says_transient_local_only_of_the_latched_topics() -> None:
    allowed = ("latched", "--qos-durability", *topics.LATCHED_TOPICS)
    paragraphs = re.split(r"\n\s*\n", FENCE.sub("", README.read_text()))
    wrong = [p for p in paragraphs if re.search(r"transient[ -]local", p, re.I)
             and not any(word in p for word in allowed)]
    assert wrong == []
