"""Operating-system options of a node process: CPU affinity, SCHED_FIFO, nice, the GC.

What real-time ROS users set (ROS 2 real-time working group; ros2_control's
``lock_memory`` and ``thread_priority``), as environment variables so that any launcher
(``ros2 run``, run.sh, the benchmarks) can give them to one node without a parameter:

- ``UWARM_CPUS_<NODE>``: CPUs to pin the process to, e.g. ``0`` or ``0,1``
  (``os.sched_setaffinity``). Default: any.
- ``UWARM_FIFO_<NODE>``: a SCHED_FIFO priority 1-99 (``os.sched_setscheduler``) for
  the node's own thread (the one that spins it and runs its callbacks): it runs before
  every normal thread on its CPUs. The middleware's threads stay SCHED_OTHER (unless
  ``UWARM_FIFO_MIDDLEWARE_<NODE>`` below): at the node's FIFO priority on the same CPU, a
  Fast DDS thread that busy-waits is never preempted by the thread it waits for (seen,
  with every thread at the node's priority: the real-time plant stopped mid-run, a Fast
  DDS thread at 100 % of CPU 0). Where not permitted (no CAP_SYS_NICE, a container's
  limits) the node stays SCHED_OTHER and says so. Default: off.
- ``UWARM_FIFO_MIDDLEWARE_<NODE>``: a SCHED_FIFO priority for Fast DDS's receive and
  event threads (:data:`MIDDLEWARE_THREADS`, by name), below the node thread's
  ``UWARM_FIFO_<NODE>`` (refused otherwise). The node thread then waits less inside
  ``publish``: Fast DDS takes locks there that those threads hold for a moment, and a
  SCHED_OTHER holder can be kept off the CPU for milliseconds by any normal thread beside
  it (the ocean beside the plant). Every other thread stays SCHED_OTHER: Fast DDS's
  asynchronous writer thread (``dds.asyn.*``) busy-waits for a writer's lock by design,
  and at SCHED_FIFO beside the thread holding it, that never runs (seen: the plant hung
  mid-run, that thread at 100 % of CPU 0). Default: off.
- ``UWARM_NICE_<NODE>``: a nice increment (``os.nice``), e.g. 19 for a recorder that
  should yield to the loop. Default: 0.
- ``UWARM_GC``: ``freeze`` (default) moves what start-up made out of the collector's
  generations (``gc.freeze``), so a collection in the loop walks only new objects;
  ``off`` also disables the cyclic collector for the run (the hot paths make no
  cycles; reference counting still frees everything); ``on`` leaves it alone.

``<NODE>`` is the node's name in capitals (PLANT, OCEAN, CONTROLLER, RECORDER).
Affinity and nice are set on every thread of the process (the middleware's too), once
the node exists; ``UWARM_FIFO_<NODE>`` on the calling thread alone,
``UWARM_FIFO_MIDDLEWARE_<NODE>`` on the receive and event threads that exist then.
Every option degrades to a logged note, never an error: a node runs wherever it can.
"""
from __future__ import annotations

import gc
import os
import re
import threading
from collections.abc import Callable, Mapping

#: Fast DDS's (2.x) names for the threads that take what comes (receive: shared memory,
#: UDP and TCP, by port) and run its timers (events). They block when idle and take their
#: locks blocking; the asynchronous writer's thread (dds.asyn.*) spins on try_lock
#: (Fast DDS 2.14, FlowControllerImpl::run) and is left out.
MIDDLEWARE_THREADS = re.compile(r"dds\.(shm|udp|tcp)\.\d+|dds\.ev\.\d+")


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
    middleware = env.get(f"UWARM_FIFO_MIDDLEWARE_{key}", "").strip()
    if middleware:
        done["middleware_fifo"] = middleware_fifo(middleware, done.get("fifo", ""), key, tids)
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


def thread_name(tid: int) -> str:
    """The name of thread ``tid`` of this process ("" if it has ended)."""
    try:
        with open(f"/proc/self/task/{tid}/comm") as comm:
            return comm.read().strip()
    except OSError:
        return ""


def middleware_fifo(value: str, node_fifo: str, key: str, tids: list[int]) -> str:
    """SCHED_FIFO ``value`` on the threads of ``tids`` named as MIDDLEWARE_THREADS, if it is
    below the node thread's priority ``node_fifo`` (what apply gave it); what was done."""
    try:
        priority = int(value)
        below = int(node_fifo) if node_fifo.isdigit() else 0
        if below < 2:
            raise ValueError(f"needs the node thread at a SCHED_FIFO priority above it "
                             f"(UWARM_FIFO_{key}: {node_fifo or 'not set'})")
        if not 1 <= priority < below:
            raise ValueError(f"priority {priority} not in 1..{below - 1}, below the node "
                             f"thread's {below}")
        me = threading.get_native_id()
        chosen = [tid for tid in tids
                  if tid != me and MIDDLEWARE_THREADS.fullmatch(thread_name(tid))]
        if not chosen:
            raise ValueError("no thread named as Fast DDS's receive and event threads")
        for tid in chosen:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            except ProcessLookupError:  # a thread that ended since it was listed
                pass
        return f"{priority} ({len(chosen)} threads)"
    except (ValueError, OSError, AttributeError) as err:
        return f"refused, SCHED_OTHER ({err})"
