"""Commanded base twists for the trot expert: random targets held for a few seconds, smoothed.

A schedule is a sequence of segments. Each segment draws a target twist (v_x, v_y, w_z) in the
heading frame -- zero (trotting in place) with probability ``stand_prob``, otherwise uniform in the
configured box -- holds it for a random 2-5 s, and blends from the previous target with a cubic
smoothstep over ``ramp_s`` at the start of the segment. Between ramps the command is exactly
constant, so "the command changed at tick k" is simply ``twist[k] != twist[k - 1]``.

Each segment also draws the swing apex height the expert steps with (uniform in
``swing_height_range``, blended over the same ramp): data with a range of step heights lets a
model trained on it represent higher and lower steps, not one fixed step.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..errors import OscError


@dataclass(frozen=True)
class CommandConfig:
    """Ranges and timing of random twist commands."""

    vx_range: tuple[float, float] = (-0.3, 0.6)
    vy_range: tuple[float, float] = (-0.2, 0.2)
    wz_range: tuple[float, float] = (-0.6, 0.6)
    hold_s: tuple[float, float] = (2.0, 5.0)
    ramp_s: float = 0.5
    #: Probability that a segment commands zero twist (trotting in place).
    stand_prob: float = 0.15
    #: Duration of the zero-twist segment every schedule starts with (s); 0 for none.
    initial_stand_s: float = 1.0
    #: Swing apex height above the ground (m, toe clearance) per segment; the first segment takes the midpoint.
    swing_height_range: tuple[float, float] = (0.05, 0.11)

    def __post_init__(self) -> None:
        for name in ("vx_range", "vy_range", "wz_range", "hold_s", "swing_height_range"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise OscError(f"command {name} must be (low, high) with low <= high, got {(lo, hi)}")
        if self.hold_s[0] <= 0:
            raise OscError(f"command hold_s must be positive, got {self.hold_s}")
        if not 0.0 <= self.ramp_s <= self.hold_s[0]:
            raise OscError(f"command ramp_s must be in [0, {self.hold_s[0]}] (the shortest hold), got {self.ramp_s}")
        if not 0.0 <= self.stand_prob <= 1.0:
            raise OscError(f"command stand_prob must be in [0, 1], got {self.stand_prob}")
        if not self.swing_height_range[0] > 0:
            raise OscError(f"command swing_height_range must be positive, got {self.swing_height_range}")
        if self.initial_stand_s < 0:
            raise OscError(f"command initial_stand_s must be >= 0, got {self.initial_stand_s}")

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (for manifests)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class CommandSchedule:
    """A command per tick and the segments it was made from.

    ``twist`` has shape (ticks, 3): v_x, v_y (m/s), w_z (rad/s) in the heading frame;
    ``swing_height`` (ticks,) the swing apex height (m). ``segment_starts[i]`` is the first tick of
    segment ``i``, whose target is ``targets[i]`` at swing height ``swing_heights[i]``.
    """

    twist: np.ndarray
    segment_starts: tuple[int, ...]
    targets: tuple[tuple[float, float, float], ...]
    swing_height: np.ndarray
    swing_heights: tuple[float, ...]


def command_schedule(
    ticks: int, rate_hz: float, seed: int | np.random.Generator, config: CommandConfig | None = None
) -> CommandSchedule:
    """A seeded random twist schedule of ``ticks`` control ticks at ``rate_hz``."""
    cfg = config or CommandConfig()
    if ticks < 0:
        raise OscError(f"command schedule length must be >= 0 ticks, got {ticks}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    # twist and swing height as one (ticks, 4) array, blended together
    out = np.zeros((ticks, 4))
    ramp = max(1, round(cfg.ramp_s * rate_hz)) if cfg.ramp_s > 0 else 0
    starts: list[int] = []
    targets: list[np.ndarray] = []
    prev = np.array([0.0, 0.0, 0.0, 0.5 * (cfg.swing_height_range[0] + cfg.swing_height_range[1])])
    out[:] = prev
    k = 0
    if cfg.initial_stand_s > 0:
        starts.append(0)
        targets.append(prev)
        k = min(ticks, round(cfg.initial_stand_s * rate_hz))
    while k < ticks:
        hold = max(1, round(rng.uniform(*cfg.hold_s) * rate_hz))
        if rng.random() < cfg.stand_prob:
            twist = np.zeros(3)
        else:
            twist = np.array([rng.uniform(*cfg.vx_range), rng.uniform(*cfg.vy_range), rng.uniform(*cfg.wz_range)])
        target = np.append(twist, rng.uniform(*cfg.swing_height_range))
        end = min(ticks, k + hold)
        out[k:end] = target
        if ramp:
            n = min(ramp, end - k)
            s = np.arange(1, n + 1) / ramp
            out[k : k + n] = prev + (target - prev) * (s * s * (3.0 - 2.0 * s))[:, None]
        starts.append(k)
        targets.append(target)
        prev = target
        k = end
    return CommandSchedule(
        twist=np.ascontiguousarray(out[:, :3]), segment_starts=tuple(starts),
        targets=tuple((float(t[0]), float(t[1]), float(t[2])) for t in targets),
        swing_height=np.ascontiguousarray(out[:, 3]), swing_heights=tuple(float(t[3]) for t in targets))
