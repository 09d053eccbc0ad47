"""uw_arm_sim.graph.realtime: a node's OS options apply where permitted, else say why.

Each case runs in a child process (scheduling and affinity are per process).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from uw_arm_sim.graph import realtime

pytestmark = pytest.mark.process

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


MIDDLEWARE_CHILD = (
    "import json, os, sys, threading; from uw_arm_sim.graph import realtime; "
    "e = threading.Event(); ts = [threading.Thread(target=e.wait) for _ in range(2)]; "
    "[t.start() for t in ts]; names = json.loads(sys.argv[2]); "
    "[open(f'/proc/self/task/{t.native_id}/comm', 'w').write(n) for t, n in zip(ts, names)]; "
    "done = realtime.apply('plant', log=lambda s: None, env=json.loads(sys.argv[1])); "
    "print(json.dumps([done, [os.sched_getscheduler(0), os.sched_getparam(0).sched_priority]]"
    " + [[os.sched_getscheduler(t.native_id), os.sched_getparam(t.native_id).sched_priority]"
    " for t in ts])); e.set()")
FAST_DDS_NAMES = ["dds.ev.0", "dds.asyn.0.0"]  # an event thread, the asynchronous writer's


def middleware_in_child(env: dict[str, str], names: list[str] = FAST_DDS_NAMES
                        ) -> tuple[dict, list[int], list[int], list[int]]:
    """What apply did, then (policy, priority) of the calling thread and of two other
    threads named ``names``."""
    out = subprocess.run([sys.executable, "-c", MIDDLEWARE_CHILD, json.dumps(env),
                          json.dumps(names)], capture_output=True, text=True, check=True,
                         timeout=60)
    done, mine, first, second = json.loads(out.stdout)
    return done, mine, first, second


def test_fast_dds_receive_and_event_threads_are_known_by_name():
    for name in ("dds.ev.0", "dds.shm.7003", "dds.udp.30917", "dds.tcp.7400"):
        assert realtime.MIDDLEWARE_THREADS.fullmatch(name), name
    for name in ("dds.asyn.0.0", "dds.shm.wdog", "python", "dds.ev.x", "xdds.ev.0"):
        assert not realtime.MIDDLEWARE_THREADS.fullmatch(name), name


def test_middleware_threads_at_sched_fifo_below_the_node_thread():
    """UWARM_FIFO_MIDDLEWARE_<NODE>: the receive and event threads at their own priority,
    lower; the asynchronous writer's thread (busy-waits for locks) stays SCHED_OTHER."""
    done, mine, event, asynchronous = middleware_in_child(
        {"UWARM_FIFO_PLANT": "10", "UWARM_FIFO_MIDDLEWARE_PLANT": "4"})
    assert asynchronous == [os.SCHED_OTHER, 0]
    if done["fifo"] != "10":  # SCHED_FIFO not permitted here: all stay SCHED_OTHER
        assert done["middleware_fifo"].startswith("refused")
        assert mine[0] == event[0] == os.SCHED_OTHER
        return
    assert done["middleware_fifo"] == "4 (1 threads)"
    assert mine == [os.SCHED_FIFO, 10]
    assert event == [os.SCHED_FIFO, 4]


@pytest.mark.parametrize("env, names, why", [
    ({"UWARM_FIFO_MIDDLEWARE_PLANT": "4"}, FAST_DDS_NAMES, "needs the node thread"),
    ({"UWARM_FIFO_PLANT": "high", "UWARM_FIFO_MIDDLEWARE_PLANT": "4"}, FAST_DDS_NAMES,
     "needs the node thread"),
    ({"UWARM_FIFO_PLANT": "10", "UWARM_FIFO_MIDDLEWARE_PLANT": "10"}, FAST_DDS_NAMES,
     "not in 1..9"),
    ({"UWARM_FIFO_PLANT": "10", "UWARM_FIFO_MIDDLEWARE_PLANT": "0"}, FAST_DDS_NAMES,
     "not in 1..9"),
    ({"UWARM_FIFO_PLANT": "10", "UWARM_FIFO_MIDDLEWARE_PLANT": "x"}, FAST_DDS_NAMES,
     "invalid literal"),
    ({"UWARM_FIFO_PLANT": "10", "UWARM_FIFO_MIDDLEWARE_PLANT": "4"}, ["worker", "python"],
     "no thread named"),
])
def test_middleware_fifo_refused_with_the_reason(env, names, why):
    """Not below the node thread (a middleware thread that busy-waits would never let it
    run), no node thread at SCHED_FIFO, or no Fast DDS thread to give it to: refused, and
    the other threads stay SCHED_OTHER."""
    done, _, first, second = middleware_in_child(env, names)
    if env.get("UWARM_FIFO_PLANT") == "10" and done["fifo"] != "10":
        pytest.skip("SCHED_FIFO is not permitted here, so no priority is below the node's")
    assert done["middleware_fifo"].startswith("refused") and why in done["middleware_fifo"]
    assert first[0] == second[0] == os.SCHED_OTHER


RCLPY_CHILD = (
    "import json, os, rclpy; from uw_arm_sim.graph import realtime; rclpy.init(); "
    "node = rclpy.create_node('realtime_options_probe'); "
    "done = realtime.apply('plant', log=lambda s: None, env={'UWARM_FIFO_PLANT': '10', "
    "'UWARM_FIFO_MIDDLEWARE_PLANT': '4'}); "
    "print(json.dumps([done, {realtime.thread_name(t): os.sched_getscheduler(t) "
    "for t in realtime.threads()}])); node.destroy_node(); rclpy.shutdown()")


def test_a_node_s_fast_dds_threads_are_found_and_its_asynchronous_writer_left_alone():
    """With the middleware the package runs on: the option finds its receive and event
    threads by their names (a Fast DDS that named them otherwise would fail here)."""
    out = subprocess.run([sys.executable, "-c", RCLPY_CHILD], capture_output=True,
                         text=True, check=True, timeout=120)
    done, policies = json.loads(out.stdout.splitlines()[-1])
    if done["fifo"] != "10":
        pytest.skip("SCHED_FIFO is not permitted here")
    fifo = {name for name, policy in policies.items() if policy == os.SCHED_FIFO}
    assert any(name.startswith("dds.ev.") for name in fifo), policies
    assert any(name.startswith(("dds.shm.", "dds.udp.")) for name in fifo), policies
    assert all(policies[name] == os.SCHED_OTHER for name in policies
               if name.startswith("dds.asyn.")), policies
