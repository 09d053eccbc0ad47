"""Wall-clock pacing and lateness statistics for the plant's real-time mode. ROS-free."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Pacer:
    """Slots one period apart from start (s, monotonic); records how late each step began.

    A step that began a whole period or more late overran: the slots it missed are
    skipped, not caught up, as ros2_control's controller manager does. A burst of
    catch-up steps would apply one old command to every one of them (nothing answers
    between them) and can throw the loop off; skipped, sim time falls behind wall time
    by a period a slot, and the next step is due within a period. A step is late when
    it began after the next step's deadline: it overran its slot.
    """

    period: float  #: s of wall time per step (dt / real-time factor)
    start: float  #: s, monotonic time of step 0
    lateness: list[float] = field(default_factory=list)  #: s, one per step taken
    missed: int = 0  #: slots skipped after overruns (no step was taken in them)

    def deadline(self, k: int) -> float:
        return self.start + (k + self.missed) * self.period

    def record(self, k: int, now: float) -> float:
        """Note that step k began at ``now`` (skipping the slots it missed); its lateness, s."""
        late = max(0.0, now - self.deadline(k))
        self.lateness.append(late)
        self.missed += int(late // self.period)
        return late

    def summary(self) -> dict[str, float]:
        """p50, p99, max lateness (ms), late steps and their share (%), missed slots and
        the share of slots late or missed (%)."""
        if not self.lateness:
            return {"steps": 0, "p50_ms": 0.0, "p99_ms": 0.0, "max_ms": 0.0,
                    "late": 0, "late_pct": 0.0, "missed": 0, "late_or_missed_pct": 0.0}
        late = np.asarray(self.lateness)
        overruns = int(np.count_nonzero(late > self.period))
        return {
            "steps": late.size,
            "p50_ms": float(np.percentile(late, 50) * 1e3),
            "p99_ms": float(np.percentile(late, 99) * 1e3),
            "max_ms": float(late.max() * 1e3),
            "late": overruns,
            "late_pct": 100.0 * overruns / late.size,
            "missed": self.missed,
            "late_or_missed_pct": 100.0 * (overruns + self.missed) / (late.size + self.missed),
        }
