"""The reaching drive (Eq. 9): a decaying rotation from the start latent to the goal latent."""

from __future__ import annotations

import numpy as np


def reaching_drive(z_start: np.ndarray, z_goal: np.ndarray, horizon: int) -> np.ndarray:
    """Latent trajectory R(0..T), shape ``(T + 1, D)``, from ``z_start`` to ``z_goal``.

    Dimensions 0 and 1 follow Eq. 9: with Δ = z_start − z_goal,
    A_k = ‖Δ_{0,1}‖(1 − k/T), φ_k = atan2(Δ_1, Δ_0)(1 − k/T) and
    R(k) = (A_k cos φ_k + z_goal,0, A_k sin φ_k + z_goal,1): a rotation whose radius and angle
    shrink to zero, so it starts at z_start and ends at z_goal. With a latent larger than 2, the
    other dimensions move linearly from start to goal. R(0) is z_start and R(T) is z_goal exactly
    (the end points are set, not recomputed through cos/sin, so no rounding moves them).
    """
    z_start = np.asarray(z_start, dtype=np.float64)
    z_goal = np.asarray(z_goal, dtype=np.float64)
    if z_start.shape != z_goal.shape or z_start.ndim != 1 or z_start.shape[0] < 2:
        raise ValueError(f"z_start and z_goal must be vectors of the same size ≥ 2, got {z_start.shape}, "
                         f"{z_goal.shape}")
    if horizon < 1:
        raise ValueError(f"horizon T must be ≥ 1, got {horizon}")
    k = np.arange(horizon + 1, dtype=np.float64)
    decay = 1.0 - k / horizon
    delta = z_start - z_goal
    amp = np.hypot(delta[0], delta[1]) * decay
    phi = np.arctan2(delta[1], delta[0]) * decay
    out = z_start[None, :] + (k / horizon)[:, None] * (z_goal - z_start)[None, :]
    out[:, 0] = amp * np.cos(phi) + z_goal[0]
    out[:, 1] = amp * np.sin(phi) + z_goal[1]
    out[0], out[-1] = z_start, z_goal
    return out
