"""Runs do not cross: two process graphs on two ROS domains at once, each its own reference."""
from __future__ import annotations

import numpy as np
import pytest
from graph_harness import assert_bag_is_reference

from uw_arm_sim.bag import bagio
from uw_arm_sim.graph import topics
from uw_arm_sim.harness.lockstep import STEPS, Graph, reference, topic_counts

pytestmark = pytest.mark.process

@pytest.fixture
def second_domain_id():
    """Another domain for the same test, from conftest's pool."""
    import conftest  # the fixture module pytest loaded; its pool lends the block

    domain = conftest.DOMAINS.take()
    conftest.DOMAINS.had_processes.add(domain)
    yield domain
    conftest.DOMAINS.give_back(domain)


def test_a_block_of_domains_held_by_one_test_process_is_not_lent_to_another():
    """conftest's block lock: a second claim, as a test run of another tree on the same
    machine makes, gets a block of its own, until it lets go."""
    import conftest

    conftest.DOMAINS.give_back(conftest.DOMAINS.take())  # this process's block, held
    claims = [conftest._claim_block() for _ in range(2)]
    try:
        firsts = {min(conftest.DOMAINS.free), *(first for first, _ in claims)}
        assert len(firsts) == 3, firsts
        assert all(d % conftest.BLOCK_SIZE == conftest.FIRST_DOMAIN % conftest.BLOCK_SIZE
                   and conftest.FIRST_DOMAIN <= d <= 232 - conftest.BLOCK_SIZE + 1
                   for d in firsts), firsts
        claims.pop()[1].close()  # let go: claimable again, the held ones still not
        again, lock = conftest._claim_block()
        lock.close()
        assert again not in {min(conftest.DOMAINS.free), claims[0][0]}, again
    finally:
        for _, lock in claims:
            lock.close()


def test_two_graphs_on_two_domains_side_by_side_do_not_cross(
        tmp_path, ros_env, domain_id, second_domain_id):
    runs = {"adaptive_robust": domain_id, "baseline": second_domain_id}
    graphs = {mode: Graph(tmp_path / mode, mode, {**ros_env, "ROS_DOMAIN_ID": str(domain)})
              for mode, domain in runs.items()}
    try:
        for graph in graphs.values():
            graph.start()
        status = {mode: graph.finish() for mode, graph in graphs.items()}
    finally:
        for graph in graphs.values():
            graph.stop()
    for mode, graph in graphs.items():
        assert status[mode] == dict.fromkeys(status[mode], 0), f"{mode}\n{graph.logs_tail()}"
        # A crossed graph would double the plant's inputs and the recorder's messages.
        assert "second message" not in graph.log("plant"), graph.logs_tail()
        assert topic_counts(graph.bag) == dict.fromkeys(topics.GRAPH_TOPICS, STEPS + 1), \
            graph.logs_tail()
        assert_bag_is_reference(graph.bag, reference(mode, STEPS))
    # The two runs differ: each followed its own controller.
    a, b = (bagio.bag_arrays(g.bag)["commands"] for g in graphs.values())
    assert np.max(np.abs(a - b)) > 1e-3

