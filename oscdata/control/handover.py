"""Hand-over between two controllers of one rollout: the trot expert warms up, the latent walker takes over."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..sim.quadruped import JointCommand, TickState
from ..sim.quadruped_rollout import QuadrupedController
from .walking import LatentWalker


class HandOver:
    """``first`` (the trot expert) until the walker's start tick, the :class:`LatentWalker` after it; the
    walker sees every row from the first tick on and starts once the last row before its tick is in."""

    def __init__(self, first: QuadrupedController, walker: LatentWalker) -> None:
        self.first, self.walker = first, walker

    @property
    def gait_phase(self) -> float:
        """The phase logged for the coming tick: the expert's clock, then the drive's."""
        return self.walker.gait_phase if self.walker.started else self.first.gait_phase

    def act(self, tick: int, state: TickState, command: Sequence[float]) -> JointCommand:
        """The active controller's servo command."""
        if tick < self.walker.start_tick:
            return self.first.act(tick, state, command)
        return self.walker.act(tick, state, command)

    def observe(self, tick: int, row: np.ndarray) -> None:
        """Both see the row; the walker starts after the last tick before its own."""
        self.first.observe(tick, row)
        self.walker.observe(tick, row)
        if tick == self.walker.start_tick - 1:
            self.walker.start()
