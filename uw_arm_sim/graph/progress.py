"""One progress line for long work: a sweep's runs, an animation's frames, a plant's steps.

ROS-free. On a terminal the line is rewritten in place; elsewhere (a log, a pipe) a line
every ``period`` s of work that lasts longer than that, so long work shows progress and
short work prints nothing.
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO


class Progress:
    """``done`` of ``total`` units (``unit``), with the time spent and an estimate of what
    is left; ``sim_dt`` (s of sim time a unit, a plant's steps) adds the sim time and the
    real-time factor.

    On a terminal each :meth:`update` redraws the line, :meth:`reach` and :meth:`partial`
    at most every ``redraw`` s (and at the end); off one a line every ``period`` s (None:
    nothing). ``started=False``: the clock starts at the first report, not here (a node
    built before its run starts).
    """

    def __init__(self, total: int, label: str, unit: str = "runs", stream: TextIO | None = None,
                 enabled: bool | None = None, period: float | None = 10.0, redraw: float = 0.2,
                 clock: Callable[[], float] = time.monotonic, sim_dt: float | None = None,
                 started: bool = True) -> None:
        self.total, self.label, self.unit, self.sim_dt = total, label, unit, sim_dt
        self.done, self.part = 0, 0.0  # units done; of the unit in hand (a batch's runs)
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.period, self.redraw, self.clock = period, redraw, clock
        self.start: float | None = None
        self.last_line = self.last_drawn = -math.inf
        self.shown = False
        if started:
            self.start = self.last_line = clock()
            self._draw()

    def update(self, n: int = 1) -> None:
        """``n`` more units done."""
        self.done += n
        self.part = 0.0
        self._draw()

    def reach(self, done: int) -> None:
        """``done`` units done so far."""
        self.done, self.part = done, 0.0
        if self.enabled or self.period is not None:  # else nothing to draw: no clock read
            self._draw_if_due(final=done >= self.total)

    def partial(self, part: float) -> None:
        """The work in hand has done ``part`` units' worth."""
        self.part = part
        self._draw_if_due()

    def close(self) -> None:
        if self.enabled and self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False

    def _text(self, now: float) -> str:
        done = self.done + self.part
        elapsed = now - (now if self.start is None else self.start)
        left = elapsed / done * (self.total - done) if done else math.nan
        eta = f", ~{left:.0f} s left" if done and done < self.total else ""
        text = f"{done:.0f}/{self.total} {self.unit}, {elapsed:.1f} s{eta}"
        if self.sim_dt is not None:
            factor = done * self.sim_dt / max(elapsed, 1e-9)
            text += f", t = {done * self.sim_dt:.3f} s, {factor:.2f}x real time"
        return text

    def _draw_if_due(self, final: bool = False) -> None:
        if final or self.clock() - self.last_drawn >= self.redraw:
            self._draw()

    def _draw(self) -> None:
        now = self.clock()
        if self.start is None:
            self.start = self.last_line = now
        self.last_drawn = now
        if not self.enabled:
            if self.period is not None and now - self.last_line >= self.period:
                self.last_line = now
                self.stream.write(f"{self.label}: {self._text(now)}\n")
                self.stream.flush()
            return
        width = 30
        filled = int(width * (self.done + self.part) // max(self.total, 1))
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (width - filled)}] "
                          f"{self._text(now)}\x1b[K")
        self.stream.flush()
        self.shown = True
