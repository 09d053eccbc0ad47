"""Operating-system options of a node process: CPU affinity, SCHED_FIFO, nice, the GC.

What real-time ROS users set (ROS 2 real-time working group; ros2_control's
``lock_memory`` and ``thread_priority``), as environment variables so that any launcher
(``ros2 run``, run.sh, the benchmarks) can give them to one node without a parameter:

- ``UWARM_CPUS_<NODE>``: CPUs to pin the process to, e.g. ``0`` or ``0,1``
  (``os.sched_setaffinity``). Default: any.
- ``UWARM_FIFO_<NODE>``: a SCHED_FIFO priority 1-99 (``os.sched_setscheduler``) for
  the node's own thread (the one that spins it and runs its callbacks): it runs before
  every normal thread on its CPUs. The middleware's threads stay SCHED_OTHER: at the
  node's FIFO priority on the same CPU, a Fast DDS thread that busy-waits is never
  preempted by the thread it waits for (seen: the real-time plant stopped mid-run, its
  event thread at 100 % of CPU 0). Where not permitted (no CAP_SYS_NICE, a container's
  limits) the node stays SCHED_OTHER and says so. Default: off.
- ``UWARM_NICE_<NODE>``: a nice increment (``os.nice``), e.g. 19 for a recorder that
  should yield to the loop. Default: 0.
- ``UWARM_GC``: ``freeze`` (default) moves what start-up made out of the collector's
  generations (``gc.freeze``), so a collection in the loop walks only new objects;
  ``off`` also disables the cyclic collector for the run (the hot paths make no
  cycles; reference counting still frees everything); ``on`` leaves it alone.

``<NODE>`` is the node's name in capitals (PLANT, OCEAN, CONTROLLER, RECORDER).
Affinity and nice are set on every thread of the process (the middleware's too), once
the node exists; SCHED_FIFO on the calling thread alone.
Every option degrades to a logged note, never an error: a node runs wherever it can.
"""
from __future__ import annotations

import gc
import os
from collections.abc import Callable, Mapping


def threads() -> list[int]:
    """The ids of this process's threads (Linux: /proc/self/task), this one if unknown.

    Scheduling, affinity and nice are per thread on Linux, and the middleware's
    threads (Fast DDS's receive and event threads) exist once the node does: each
    option is set on every one of them.
    """
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:
        return [0]


def apply(node: str, log: Callable[[str], None] = print,
          env: Mapping[str, str] | None = None) -> dict[str, str]:
    """Apply the options set for ``node`` (call it once the node exists, from the thread
    that will spin it); what was applied or refused, by option."""
    env = os.environ if env is None else env
    key = node.upper()
    done: dict[str, str] = {}
    tids = threads()
    cpus = env.get(f"UWARM_CPUS_{key}", "").strip()
    if cpus:
        try:
            wanted = {int(c) for c in cpus.split(",") if c.strip()}
            for tid in tids:
                os.sched_setaffinity(tid, wanted)
            done["cpus"] = ",".join(str(c) for c in sorted(os.sched_getaffinity(0)))
        except (ValueError, OSError) as err:
            done["cpus"] = f"refused ({err})"
    nice = env.get(f"UWARM_NICE_{key}", "").strip()
    if nice:
        try:
            value = os.getpriority(os.PRIO_PROCESS, 0) + int(nice)
            for tid in tids:
                os.setpriority(os.PRIO_PROCESS, tid, value)
            done["nice"] = str(os.getpriority(os.PRIO_PROCESS, 0))
        except (ValueError, OSError) as err:
            done["nice"] = f"refused ({err})"
    fifo = env.get(f"UWARM_FIFO_{key}", "").strip()
    if fifo:
        try:
            priority = int(fifo)
            if not 1 <= priority <= 99:
                raise ValueError(f"priority {priority} not in 1..99")
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done["fifo"] = str(priority)
        except (ValueError, OSError, AttributeError) as err:
            done["fifo"] = f"refused, SCHED_OTHER ({err})"
    mode = env.get("UWARM_GC", "freeze").strip() or "freeze"
    if mode in ("freeze", "off"):
        gc.collect()
        gc.freeze()
        if mode == "off":
            gc.disable()
        done["gc"] = mode
    elif mode != "on":
        done["gc"] = f"unknown UWARM_GC={mode!r}, left on"
    noted = {k: v for k, v in done.items() if k != "gc" or v not in ("freeze",)}
    if noted:
        log("process options: " + ", ".join(f"{k} {v}" for k, v in noted.items()))
    return done
