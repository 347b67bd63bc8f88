"""Push recovery measured on the base: how far a push throws it, and how fast it is back in band.

Lateral velocity (heading frame) and roll count as "in band" within ``vy_band`` / ``roll_band``
of their means over the second before the push (which absorbs the gait's own sway); the recovery
time of each is the time from the start of the push until it is in band for good (``inf`` if it
never is within the episode).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import OscError
from ..layout import Episode
from .motion import heading_twist, roll_pitch_yaw

#: Seconds before a push whose mean defines the band.
BASELINE_S = 1.0


@dataclass(frozen=True)
class PushRecovery:
    """Recovery from one push: times in s from its onset, peak deviations from the pre-push means
    (m/s, rad), the largest deviations over the second before it, and the bands used."""

    recovery_s: float
    vy_recovery_s: float
    roll_recovery_s: float
    peak_vy_dev: float
    peak_roll_dev: float
    pre_vy_envelope: float
    pre_roll_envelope: float
    vy_band: float
    roll_band: float

    def to_dict(self) -> dict[str, float | None]:
        """JSON-able form (infinities as ``None``)."""
        return {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in asdict(self).items()}


def recovery_time(dev: np.ndarray, band: float, dt: float) -> float:
    """Time until ``|dev|`` (sampled every ``dt`` from the onset) stays within ``band`` for good."""
    outside = np.flatnonzero(np.abs(dev) > band)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(dev) - 1:
        return math.inf
    return (outside[-1] + 1) * dt


def push_recovery(episode: Episode, push_tick: int, *, vy_band: float = 0.1, roll_band: float = 0.1) -> PushRecovery:
    """How the base of ``episode`` recovered from the push that started at ``push_tick``."""
    rate = episode.layout.rate_hz
    baseline = round(BASELINE_S * rate)
    if not baseline <= push_tick < len(episode):
        raise OscError(f"push recovery needs {BASELINE_S:g} s before the push and the push inside the episode; "
                       f"push at tick {push_tick} of {len(episode)}")
    vy = heading_twist(episode)[:, 1]
    roll = roll_pitch_yaw(episode)[:, 0]
    pre = slice(push_tick - baseline, push_tick)
    vy_dev = vy[push_tick:] - vy[pre].mean()
    roll_dev = roll[push_tick:] - roll[pre].mean()
    dt = 1.0 / rate
    vy_rec = recovery_time(vy_dev, vy_band, dt)
    roll_rec = recovery_time(roll_dev, roll_band, dt)
    return PushRecovery(
        recovery_s=max(vy_rec, roll_rec),
        vy_recovery_s=vy_rec,
        roll_recovery_s=roll_rec,
        peak_vy_dev=float(np.abs(vy_dev).max()),
        peak_roll_dev=float(np.abs(roll_dev).max()),
        pre_vy_envelope=float(np.abs(vy[pre] - vy[pre].mean()).max()),
        pre_roll_envelope=float(np.abs(roll[pre] - roll[pre].mean()).max()),
        vy_band=vy_band,
        roll_band=roll_band,
    )
