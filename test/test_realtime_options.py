"""uw_arm_sim.graph.realtime: a node's OS options apply where permitted, else say why.

Each case runs in a child process (scheduling and affinity are per process).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CHILD = ("import json, os, sys; from uw_arm_sim.graph import realtime; "
         "done = realtime.apply('plant', log=lambda s: None, env=json.loads(sys.argv[1])); "
         "done['policy'] = os.sched_getscheduler(0); done['affinity'] = "
         "sorted(os.sched_getaffinity(0)); import gc; done['gc_enabled'] = gc.isenabled(); "
         "print(json.dumps(done))")


def apply_in_child(env: dict[str, str]) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(env)], capture_output=True,
                         text=True, check=True, timeout=60)
    return json.loads(out.stdout)


def test_defaults_change_nothing_but_freeze_the_gc():
    done = apply_in_child({})
    assert done["gc"] == "freeze" and done["gc_enabled"]
    assert done["policy"] == os.SCHED_OTHER
    assert set(done) == {"gc", "policy", "affinity", "gc_enabled"}


def test_affinity_nice_and_gc_off():
    cpu = min(os.sched_getaffinity(0))
    done = apply_in_child({"UWARM_CPUS_PLANT": str(cpu), "UWARM_NICE_PLANT": "5",
                           "UWARM_GC": "off", "UWARM_CPUS_OCEAN": "9999"})
    assert done["affinity"] == [cpu] and done["cpus"] == str(cpu)
    assert int(done["nice"]) >= 5
    assert done["gc"] == "off" and not done["gc_enabled"]


def test_sched_fifo_where_permitted_else_refused_and_running():
    done = apply_in_child({"UWARM_FIFO_PLANT": "10"})
    if done["fifo"] == "10":
        assert done["policy"] == os.SCHED_FIFO
    else:  # not permitted here: the process goes on under SCHED_OTHER
        assert done["fifo"].startswith("refused") and done["policy"] == os.SCHED_OTHER


@pytest.mark.parametrize("env", [{"UWARM_CPUS_PLANT": "99999"}, {"UWARM_CPUS_PLANT": "x"},
                                 {"UWARM_FIFO_PLANT": "0"}, {"UWARM_FIFO_PLANT": "high"},
                                 {"UWARM_NICE_PLANT": "lots"}])
def test_bad_or_impossible_options_are_refused_not_fatal(env):
    done = apply_in_child(env)
    (key,) = [k for k in ("cpus", "fifo", "nice") if k in done]
    assert done[key].startswith("refused"), done
    assert done["policy"] == os.SCHED_OTHER


def test_threads_that_exist_already_get_the_options_too():
    """The middleware's threads exist before the node's options are applied."""
    cpu = min(os.sched_getaffinity(0))
    code = ("import json, os, threading; from uw_arm_sim.graph import realtime; "
            "e = threading.Event(); t = threading.Thread(target=e.wait); t.start(); "
            f"realtime.apply('plant', log=lambda s: None, env={{'UWARM_CPUS_PLANT': '{cpu}', "
            "'UWARM_NICE_PLANT': '3'}); "
            "print(json.dumps([sorted(os.sched_getaffinity(t.native_id)), "
            "os.getpriority(os.PRIO_PROCESS, t.native_id)])); e.set()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    affinity, nice = json.loads(out.stdout)
    assert affinity == [cpu] and nice >= 3


def test_sched_fifo_is_for_the_node_thread_alone():
    """Another thread (the middleware's) stays SCHED_OTHER: at the node's FIFO priority on
    its CPU, a thread that busy-waits would never let the one it waits for run."""
    code = ("import json, os, threading; from uw_arm_sim.graph import realtime; "
            "e = threading.Event(); t = threading.Thread(target=e.wait); t.start(); "
            "done = realtime.apply('plant', log=lambda s: None, env={'UWARM_FIFO_PLANT': '10'}); "
            "print(json.dumps([done['fifo'], os.sched_getscheduler(0), "
            "os.sched_getscheduler(t.native_id)])); e.set()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60)
    fifo, mine, other = json.loads(out.stdout)
    assert other == os.SCHED_OTHER
    if fifo == "10":
        assert mine == os.SCHED_FIFO
    else:  # not permitted here
        assert fifo.startswith("refused") and mine == os.SCHED_OTHER
