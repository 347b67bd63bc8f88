"""Reach expert: a minimum-jerk end-effector path tracked through the OSC set-point.

At the start of an episode the expert plans the whole commanded set-point sequence at once
(vectorised), so acting is one subtraction per tick. The plan is the straight minimum-jerk path
from the start to the goal, led by ``lead`` seconds of path velocity to cancel the OSC tracking lag,
plus a smooth random lateral detour (an Ornstein–Uhlenbeck process under a bump envelope that is
zero at both ends) so the data covers the neighbourhood of the straight path; white action noise
is added under the same envelope. Past the planned duration the set-point rests on the goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from ..errors import OscError


@dataclass(frozen=True)
class ExpertConfig:
    """Expert parameters (SI units; action noise in normalised action units)."""

    #: Mean end-effector speed along the path, drawn uniformly per episode (m/s).
    speed_range: tuple[float, float] = (0.15, 0.25)
    min_duration: float = 1.0
    max_duration: float = 3.5
    #: Velocity feed-forward time (s); the OSC set-point lag is about 2 ζ / sqrt(kp) = 0.16 s.
    lead: float = 0.1
    #: Standard deviation (m) and correlation time (s) of the lateral path detour at mid-path.
    path_noise: float = 0.01
    path_noise_tau: float = 0.3
    action_noise: float = 0.02

    def __post_init__(self) -> None:
        lo, hi = self.speed_range
        if not 0 < lo <= hi:
            raise OscError(f"expert speed_range must satisfy 0 < low <= high, got {self.speed_range}")
        if not 0 < self.min_duration <= self.max_duration:
            raise OscError("expert durations must satisfy 0 < min_duration <= max_duration")
        if min(self.lead, self.path_noise, self.action_noise) < 0 or self.path_noise_tau <= 0:
            raise OscError("expert lead and noise levels must be >= 0 and path_noise_tau > 0")


def min_jerk(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-jerk blend ``10s^3 - 15s^4 + 6s^5`` and its derivative d/ds, for ``s`` clipped to [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2


class ReachExpert:
    """Plans and executes one reach per episode on an OSC set-point controller.

    ``action_scale`` is the set-point change (m) per unit action and ``dt`` the control period (s).
    """

    def __init__(self, config: ExpertConfig | None = None, *, action_scale: float, dt: float, max_ticks: int):
        self.config = config or ExpertConfig()
        self.action_scale = float(action_scale)
        self.dt = float(dt)
        self.max_ticks = int(max_ticks)
        self.duration = 0.0
        self._cmd = np.zeros((self.max_ticks + 1, 3))
        self._noise = np.zeros((self.max_ticks, 3))

    @property
    def duration_ticks(self) -> int:
        """Ticks until the planned path reaches the goal."""
        return int(np.ceil(self.duration / self.dt - 1e-9))

    def plan(self, start: np.ndarray, goal: np.ndarray, rng: np.random.Generator) -> None:
        """Plan the episode from grip-site position ``start`` to ``goal`` (base frame, m).

        Draws a fixed number of variates from ``rng`` whatever the episode length, so an episode's
        randomness depends only on its generator.
        """
        c = self.config
        start = np.asarray(start, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        delta = goal - start
        dist = float(np.linalg.norm(delta))
        speed = rng.uniform(*c.speed_range)
        white = rng.standard_normal((2, self.max_ticks + 1, 3))
        self.duration = float(np.clip(dist / speed, c.min_duration, c.max_duration))

        t = np.arange(self.max_ticks + 1) * self.dt
        blend, dblend = min_jerk(t / self.duration)
        path = start + blend[:, None] * delta
        vel = (dblend / self.duration)[:, None] * delta
        s = np.clip(t / self.duration, 0.0, 1.0)
        envelope = (16.0 * s**2 * (1.0 - s) ** 2)[:, None]

        phi = float(np.exp(-self.dt / c.path_noise_tau))
        # stationary AR(1): first sample at the stationary spread, then unit-variance innovations
        drive = white[0] * np.sqrt(1.0 - phi**2)
        drive[0] = white[0, 0]
        detour = lfilter([1.0], [1.0, -phi], drive, axis=0) * c.path_noise
        if dist > 0:
            axis = delta / dist
            detour -= (detour @ axis)[:, None] * axis  # lateral only: keep the path monotone along the reach
        self._cmd = path + c.lead * vel + envelope * detour
        self._noise = envelope[1:] * white[1, 1:] * c.action_noise

    def act(self, k: int, setpoint: np.ndarray) -> np.ndarray:
        """Normalised action at tick ``k`` that moves the controller's ``setpoint`` to the plan's tick ``k+1``."""
        j = min(k, self.max_ticks - 1)
        a = (self._cmd[j + 1] - setpoint) / self.action_scale + self._noise[j]
        return np.clip(a, -1.0, 1.0)

    def planned_setpoints(self) -> np.ndarray:
        """The commanded set-points for ticks ``0..max_ticks`` (base frame, m), before action noise."""
        return self._cmd.copy()
