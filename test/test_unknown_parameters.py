"""No setting silently ignored (uw_arm_sim.graph.param_names, graph.params.refuse_undeclared,
experiment.preflight): a key in a node's own section that the node does not declare is
refused at start (exit 2, one line naming the key and the closest declared name), by each
node and by run.sh's preflight before any node starts; a /** key only warns. The
preflight's names of what each node declares are those the nodes declare.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uw_arm_sim.experiment import preflight
from uw_arm_sim.graph import param_names

REPO = Path(__file__).resolve().parent.parent
#: node -> (scenario, a misspelled key, the name it is closest to)
MISSPELLED = {
    "controller": ("three_link", "Kd", "K_D"),
    "plant": ("three_link", "step", "steps"),
    "ocean": ("paper_case", "wave_lenght", "wave_length"),
    "recorder": ("paper_case", "bagpath", "bag_path"),
}


def scenario_with(tmp_path: Path, scenario: str, section: str, key: str, value=1.0) -> Path:
    data = yaml.safe_load((REPO / "config" / f"{scenario}.yaml").read_text())
    data.setdefault(section, {"ros__parameters": {}})["ros__parameters"][key] = value
    out = tmp_path / f"{scenario}_{section.strip('/*') or 'all'}_{key}.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def test_the_message_names_the_key_and_the_closest_name():
    assert param_names.unknown_message(["Kd"], ["K", "K_D", "mode"]) == \
        "unknown parameter 'Kd' (did you mean 'K_D'?)"
    text = param_names.unknown_message(["zzz"], ["K", "K_D", "use_sim_time"])
    assert text == "unknown parameter 'zzz'; known: K, K_D"


@pytest.mark.parametrize(("section", "node", "own"), [
    ("controller", "controller", True), ("/controller", "controller", True),
    ("/**", "controller", False), ("/*", "plant", False), ("plant", "controller", None)])
def test_sections_are_the_nodes_own_or_wildcards(section, node, own):
    mine, shared = param_names.section_keys({section: {"ros__parameters": {"k": 1}}}, node)
    assert (mine, shared) == ({"k"}, set()) if own else \
        (set(), {"k"}) if own is False else (set(), set())


@pytest.mark.process
@pytest.mark.parametrize("node", sorted(MISSPELLED))
def test_preflight_refuses_an_unknown_key_in_a_nodes_section(tmp_path, node):
    scenario, key, close = MISSPELLED[node]
    path = scenario_with(tmp_path, scenario, node, key)
    run = subprocess.run([sys.executable, "-m", "uw_arm_sim.experiment.preflight", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip().splitlines() == [
        f"run.sh: scenario {path}: {node}: unknown parameter '{key}' (did you mean '{close}'?)"]


@pytest.mark.process
def test_preflight_only_warns_of_a_wildcard_key(tmp_path):
    path = scenario_with(tmp_path, "three_link", "/**", "wave_hight")
    run = subprocess.run([sys.executable, "-m", "uw_arm_sim.experiment.preflight", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "warning: /** parameter 'wave_hight' is declared by no node" in run.stderr


@pytest.mark.parametrize("arm", ["", "three_link"])
def test_preflights_names_are_what_the_nodes_declare(context, tmp_path, arm):
    from rclpy.parameter import Parameter

    from uw_arm_controller.node import ControllerNode
    from uw_arm_sim.bag.recorder import Recorder
    from uw_arm_sim.plant.node import PlantNode
    from uw_ocean_env.node import OceanNode

    made = {"plant": lambda: PlantNode(context=context, parameter_overrides=[
                Parameter("arm_description", value=arm)]),
            "controller": lambda: ControllerNode(context=context, parameter_overrides=[
                Parameter("arm_description", value=arm)]),
            "ocean": lambda: OceanNode(context=context),
            "recorder": lambda: Recorder(context=context, parameter_overrides=[
                Parameter("bag_path", value=str(tmp_path / "bag"))])}
    for name, make in made.items():
        node = make()
        try:
            assert set(node.list_parameters([], 0).names) == preflight.declared(name, bool(arm))
        finally:
            if name == "recorder":
                node.close()
            node.destroy_node()


@pytest.mark.process
@pytest.mark.parametrize("node", sorted(MISSPELLED))
def test_each_node_refuses_an_unknown_key_in_its_section(tmp_path, launch, node):
    scenario, key, close = MISSPELLED[node]
    path = scenario_with(tmp_path, scenario, node, key)
    extra = ["-p", f"recorder:bag_path:={tmp_path / 'bag'}"] if node == "recorder" else []
    proc = launch(node, *extra, params=path, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert f"{node}: unknown parameter '{key}' (did you mean '{close}'?)" in err.splitlines()
    assert not (tmp_path / "bag").exists()  # refused before anything is written


def test_a_node_only_warns_of_a_wildcard_key(tmp_path, domain_id, monkeypatch):
    """The ocean, given a /** key that no node declares: a warning, and it runs."""
    import rclpy

    from uw_ocean_env.node import OceanNode

    path = scenario_with(tmp_path, "paper_case", "/**", "wave_hight")
    args = ["ocean", "--ros-args", "--params-file", str(path)]
    monkeypatch.setattr(sys, "argv", args)
    ctx = rclpy.Context()
    rclpy.init(args=args, context=ctx, domain_id=domain_id)
    warned: list[str] = []
    try:
        node = OceanNode(context=ctx)
        monkeypatch.setattr(type(node.get_logger()), "warning",
                            lambda self, text, **_: warned.append(text))
        from uw_arm_sim.graph.params import refuse_undeclared

        refuse_undeclared(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    assert warned == ["/** parameter 'wave_hight' not declared by ocean: ignored here "
                      "(a wildcard section is shared by every node)"]


def test_a_key_given_to_the_node_itself_is_refused(context):
    from rclpy.parameter import Parameter

    from uw_arm_sim.graph.params import UnknownParameterError
    from uw_ocean_env.node import OceanNode

    with pytest.raises(UnknownParameterError,
                       match=r"^unknown parameter 'deph' \(did you mean 'depth'\?\)$"):
        OceanNode(context=context, parameter_overrides=[Parameter("deph", value=5.0)])
