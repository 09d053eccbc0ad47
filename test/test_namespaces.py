"""Graphs under namespaces: ``-r __ns:=/NAME`` moves a whole graph, so graphs share a domain.

The names (uw_arm_sim.graph.topics, param_names) by their invariants; then three process
graphs on one ROS domain at once, the paper case under /left and /right (the two modes)
and the three-link arm under /third, each its own full run (N = 3000 steps): each bag
equals its one-process reference to 1e-12, has N + 1 messages on every graph topic, and
holds nothing of another graph (a crossed /joint_states of the three-link arm would not
even parse as a paper-case state; a crossed parameter event names its node).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from graph_harness import assert_bag_is_reference
from numpy.testing import assert_allclose, assert_array_equal

from uw_arm_sim.bag import bagio
from uw_arm_sim.experiment import arm_loop
from uw_arm_sim.experiment.arm_scenario import load_arm_scenario
from uw_arm_sim.graph import param_names, topics
from uw_arm_sim.harness.lockstep import Graph, reference, topic_counts

REPO = Path(__file__).resolve().parent.parent

CONFIG = REPO / "config"
#: the arm_loop.simulate keys of what bag_arrays reads (graph_harness.REFERENCE_KEYS's)
ARM_KEYS = {"q": "q", "dq": "dq", "effort": "effort", "commands": "tau",
            "estimates": "theta_hat", "actual": "actual", "qd": "qd", "dqd": "dqd",
            "hydro_points": "points", "current": "current", "wave": "wave"}


@pytest.mark.parametrize("topic", [*topics.GRAPH_TOPICS, *topics.LATCHED_TOPICS])
@pytest.mark.parametrize("namespace", ["/", "", "left", "/left", "/dual/left"])
def test_a_graph_topic_resolves_in_its_namespace_and_back(topic, namespace):
    resolved = topics.in_namespace(topic, namespace)
    inner = namespace.strip("/")
    assert resolved == (f"/{inner}{topic}" if inner else topic)
    assert topics.of_namespace(resolved, namespace) == topic
    assert not topics.relative(topic).startswith("/")  # a namespace moves it
    assert "/" + topics.relative(topic) == topic  # at the root: the contract's name


def test_parameter_events_stay_global():
    assert topics.relative(topics.PARAMETER_EVENTS) == topics.PARAMETER_EVENTS
    assert topics.in_namespace(topics.PARAMETER_EVENTS, "/left") == topics.PARAMETER_EVENTS


def test_a_parameters_file_in_a_namespace_names_each_node_there():
    data = {"plant": {"ros__parameters": {"steps": 5}},
            "/controller": {"ros__parameters": {"mode": "baseline"}},
            "/**": {"ros__parameters": {"use_sim_time": True}}}
    moved = param_names.in_namespace(data, "left")
    assert list(moved) == ["/left/plant", "/left/controller", "/**"]
    assert param_names.section_keys(moved, "/left/plant") == ({"steps"}, {"use_sim_time"})
    assert param_names.section_keys(moved, "/right/plant") == (set(), {"use_sim_time"})
    assert param_names.section_keys(moved, "plant") == (set(), {"use_sim_time"})
    root = param_names.in_namespace(data, "/", {"plant": {"steps": 7}, "ocean": {"g": 9.0}})
    assert root == {"/plant": {"ros__parameters": {"steps": 7}},  # the root: as written,
                    "/controller": data["/controller"], "/**": data["/**"],  # overrides
                    "/ocean": {"ros__parameters": {"g": 9.0}}}  # in the node's section
    assert data["plant"] == {"ros__parameters": {"steps": 5}}  # the file's own left alone


def arm_reference(mode: str) -> dict[str, np.ndarray]:
    sc = load_arm_scenario(CONFIG / "three_link.yaml", mode=mode)
    return arm_loop.simulate(dataclasses.replace(sc, run=dataclasses.replace(sc.run)))


def assert_bag_is_arm_reference(bag, ref: dict[str, np.ndarray]) -> None:
    run = bagio.bag_arrays(bag)
    assert_array_equal(run["t"], ref["t"])  # ns / 1e9 of the same integers: exact
    for key, ref_key in ARM_KEYS.items():
        assert run[key].shape == ref[ref_key].shape, key
        assert_allclose(run[key], ref[ref_key], rtol=0, atol=1e-12, err_msg=key)


@pytest.mark.process
@pytest.mark.timeout(1200)
def test_three_graphs_under_namespaces_on_one_domain_do_not_cross(tmp_path, ros_env):
    steps = 3000  # the scenarios' own N: every topic 3001 messages
    runs = {"left": (CONFIG / "paper_case.yaml", "adaptive_robust"),
            "right": (CONFIG / "paper_case.yaml", "baseline"),
            "third": (CONFIG / "three_link.yaml", "adaptive_robust")}
    graphs = {ns: Graph(tmp_path / ns / mode, mode, ros_env, steps, params=params,
                        namespace=ns) for ns, (params, mode) in runs.items()}
    try:
        for graph in graphs.values():
            graph.start()
        status = {ns: graph.finish(timeout=900.0) for ns, graph in graphs.items()}
    finally:
        for graph in graphs.values():
            graph.stop()
    for ns, graph in graphs.items():
        assert status[ns] == dict.fromkeys(graph.nodes, 0), f"{ns}\n{graph.logs_tail()}"
        # A crossed graph would double the plant's inputs and the recorder's messages.
        assert "second message" not in graph.log("plant"), graph.logs_tail()
        assert "dropped" not in graph.log("plant") + graph.log("controller"), graph.logs_tail()
        # The bag names the topics as at the root: every tool reads it as any bag.
        assert topic_counts(graph.bag) == dict.fromkeys(topics.GRAPH_TOPICS, steps + 1), \
            f"{ns}\n{graph.logs_tail()}"
        info = {t["name"]: t["count"] for t in bagio.bag_info(graph.bag)["topics"]}
        assert set(info) <= set(topics.RECORDED_TOPICS)
        assert info[topics.ROBOT_DESCRIPTION] == 1
        events = bagio.read_bag(graph.bag).get(topics.PARAMETER_EVENTS, [])
        assert {m.node.rpartition("/")[0] for _, m in events} <= {f"/{ns}"}, ns
    for ns in ("left", "right"):
        assert_bag_is_reference(graphs[ns].bag, reference(runs[ns][1], steps))
    assert_bag_is_arm_reference(graphs["third"].bag, arm_reference("adaptive_robust"))
    # /left and /right followed their own controllers
    a, b = (bagio.bag_arrays(graphs[ns].bag)["commands"] for ns in ("left", "right"))
    assert np.max(np.abs(a - b)) > 1e-3
