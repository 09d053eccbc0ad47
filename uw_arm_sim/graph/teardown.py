"""A deadline on a node process's teardown that needs neither the GIL nor Python.

rclpy's ``destroy_node`` (Fast DDS tearing down its entities) has hung here about once
in a hundred graph runs, holding the GIL. A Python timer cannot end such a process: its
thread never runs again. This one is a POSIX timer whose expiry starts a thread in C
that calls ``_exit(status)``, with ``faulthandler`` dumping every thread's stack just
before, so the process ends with the status it was ending with, and says where it hung.
Everything the node sent was acknowledged before the teardown (wait_for_acks), so
nothing is lost; only its endpoints linger in the graph until their lease runs out.

Linux with glibc (timer_create with SIGEV_THREAD); elsewhere :func:`exit_after` sets
nothing and returns False.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import faulthandler
import sys

#: How long destroy_node and rclpy's shutdown may take before the process ends, s.
TEARDOWN_S = 10.0

_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1


class _SigevThread(ctypes.Structure):
    _fields_ = [("function", ctypes.c_void_p), ("attribute", ctypes.c_void_p)]


class _SigevUnion(ctypes.Union):
    _fields_ = [("pad", ctypes.c_int * 12), ("thread", _SigevThread)]


class _Sigevent(ctypes.Structure):
    # union sigval first (8 bytes: its int member is the low half), as glibc lays it out
    _fields_ = [("value", ctypes.c_void_p), ("signo", ctypes.c_int),
                ("notify", ctypes.c_int), ("un", _SigevUnion)]


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("interval", _Timespec), ("value", _Timespec)]


def _libc_with_timers() -> ctypes.CDLL | None:
    if not sys.platform.startswith("linux"):
        return None
    for name in (None, ctypes.util.find_library("rt")):  # glibc >= 2.34 has them in libc
        try:
            lib = ctypes.CDLL(name, use_errno=True)
            lib.timer_create, lib.timer_settime, lib._exit  # noqa: B018 (present?)
            return lib
        except (OSError, AttributeError):
            continue
    return None


def exit_after(seconds: float, status: int) -> bool:
    """In ``seconds``, end the process with ``status`` (after a stack dump on stderr),
    whatever it is doing then; whether the deadline is set."""
    libc = _libc_with_timers()
    if libc is None:
        return False
    event = _Sigevent(value=status & 0xFF, notify=_SIGEV_THREAD)
    event.un.thread.function = ctypes.cast(libc._exit, ctypes.c_void_p).value
    timer = ctypes.c_void_p()
    if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        return False
    whole = int(seconds)
    spec = _Itimerspec(value=_Timespec(whole, int((seconds - whole) * 1e9)))
    if libc.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        return False
    # C-level too; replaces a shutdown watchdog already armed, which this deadline ends
    # sooner, and with the right status.
    faulthandler.dump_traceback_later(max(seconds - 0.5, 0.1), exit=False)
    return True
