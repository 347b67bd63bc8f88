"""The walking drive (Eq. 6–8): z_{k,d} = A_k sin³(φ_k), the phase held for ε_k ticks at multiples of π."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Phases closer than this to a multiple of π count as reaching it (floating-point steps of 2π/T).
SNAP_TOL = 1e-9


@dataclass
class WalkingDrive:
    """State machine of the phase dynamics.

    Each call to :meth:`step` returns the drive value for the current tick, A·sin³(φ), and then
    advances the phase by 2π/T — except when the phase sits at a multiple of π and the stance
    counter is below ε, in which case the phase is held and the counter counts up (Eq. 7–8).
    Floating-point phases never land on kπ exactly: a step that would cross a multiple of π
    stops on it (snaps) when ε > 0, so the hold happens at exactly kπ, where sin³ is flat.
    With ε = 0 the phase advances uniformly and the period is exactly T ticks; with ε > 0 each
    half cycle takes ⌈T/2⌉ advancing ticks plus ε held ticks.
    """

    phase: float = 0.0
    stance_counter: int = 0
    #: index n of the multiple nπ the phase sits on, or None between multiples
    at_multiple: int | None = 0

    def value(self, amplitude: float) -> float:
        """The drive value A·sin³(φ) at the current phase."""
        return amplitude * math.sin(self.phase) ** 3

    def step(self, amplitude: float, period: float, stance_ticks: int) -> float:
        """Drive value at this tick, then advance (A, T in ticks, ε may change every tick)."""
        if period <= 0:
            raise ValueError(f"drive period must be positive, got {period}")
        if stance_ticks < 0:
            raise ValueError(f"stance ticks must be >= 0, got {stance_ticks}")
        z = self.value(amplitude)
        if self.at_multiple is not None and self.stance_counter < stance_ticks:
            self.stance_counter += 1
            return z
        self.stance_counter = 0
        start = self.phase
        nxt = start + 2.0 * math.pi / period
        n_next = math.floor(start / math.pi + SNAP_TOL) + 1
        target = n_next * math.pi
        crossing = nxt >= target - SNAP_TOL * math.pi
        # with a hold ahead, stop on nπ; without one, only absorb rounding right at nπ
        if crossing and (stance_ticks > 0 or abs(nxt - target) <= SNAP_TOL * math.pi):
            self.phase, self.at_multiple = target, n_next
            return z
        self.phase, self.at_multiple = nxt, None
        return z


def walking_drive(amplitude: np.ndarray | float, period: np.ndarray | float, stance_ticks: np.ndarray | int,
                  ticks: int, phase0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll the drive out for ``ticks`` ticks with per-tick (or constant) A, T and ε.

    Returns ``(value, phase, stance_counter)`` arrays, each of length ``ticks``, giving the state
    at every tick before it advances.
    """
    amp = np.broadcast_to(np.asarray(amplitude, dtype=np.float64), (ticks,))
    per = np.broadcast_to(np.asarray(period, dtype=np.float64), (ticks,))
    eps = np.broadcast_to(np.asarray(stance_ticks, dtype=np.int64), (ticks,))
    at = int(round(phase0 / math.pi))
    drive = WalkingDrive(phase=phase0, at_multiple=at if abs(phase0 - at * math.pi) <= SNAP_TOL else None)
    values = np.empty(ticks)
    phases = np.empty(ticks)
    counters = np.empty(ticks, dtype=np.int64)
    for k in range(ticks):
        phases[k], counters[k] = drive.phase, drive.stance_counter
        values[k] = drive.step(float(amp[k]), float(per[k]), int(eps[k]))
    return values, phases, counters
