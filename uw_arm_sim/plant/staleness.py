"""Whether a real-time step applies the newest command or the safe action. ROS-free.

A command's age at the step from state k is k - j, j the state it answered. The paper
law tolerates a command applied at most MAX_COMMAND_AGE steps after its state
(msg_defs/CONTRACT.md, Real-time timing: the linearized loop's delay margin); an older
one is not applied as if it were fresh: the step takes the safe action instead.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: steps: the largest delay at which the paper loop, linearized along its reference run,
#: is stable at every step (spectral radius 0.991 at 0-2 steps, 1.006 at 3, 1.046 at 4)
MAX_COMMAND_AGE = 2


@dataclass
class Answers:
    """The controller's commands, each paired with the state it answered.

    The n-th command answers the state whose stamp the n-th desired state carries
    (CONTRACT.md, Recordings); the two come on separate topics in either order. A
    command with no desired state to come (a controller that sends none) is given the
    state it was taken at, a lower bound of its age.
    """

    commands: deque[NDArray[np.float64]] = field(default_factory=deque)
    answered: deque[int] = field(default_factory=deque)  #: steps of unpaired desired states
    #: the newest paired command and the step it answered (None: none yet)
    newest: tuple[NDArray[np.float64], int] | None = None

    def command(self, tau: NDArray[np.float64]) -> None:
        self.commands.append(tau)
        self._pair()

    def state_answered(self, j: int) -> None:
        self.answered.append(j)
        self._pair()

    def _pair(self) -> None:
        while self.commands and self.answered:
            tau, j = self.commands.popleft(), self.answered.popleft()
            # A late desired state of an older answer never replaces a newer one.
            if self.newest is None or j >= self.newest[1]:
                self.newest = (tau, j)


def is_fresh(k: int, answered: int, max_age: int) -> bool:
    """A command that answered state ``answered`` may drive the step from state k."""
    if answered > k:
        raise ValueError(f"a command cannot answer state {answered}, not yet published "
                         f"at step {k}")
    return k - answered <= max_age


@dataclass
class AgeCounts:
    """The real-time steps by the age of what they applied, for the run's report."""

    max_age: int
    fresh: int = 0  #: steps that applied the command of their own state
    held: int = 0  #: steps that applied an older one, within max_age
    safe: int = 0  #: steps under the safe action: no command, or one older than max_age

    def record(self, k: int, newest: tuple[NDArray[np.float64], int] | None) -> bool:
        """Count the step from state k; whether it applies ``newest``'s command."""
        if newest is None or not is_fresh(k, newest[1], self.max_age):
            self.safe += 1
            return False
        if newest[1] == k:
            self.fresh += 1
        else:
            self.held += 1
        return True

    def report(self) -> str:
        steps = max(1, self.fresh + self.held + self.safe)
        return (f"{self.safe} steps under the safe action ({100 * self.safe / steps:.3f} %: "
                f"no command answered a state within max_command_age = {self.max_age} "
                f"steps), {self.held} held a command 1-{self.max_age} steps old, "
                f"{self.fresh} applied their own state's")
