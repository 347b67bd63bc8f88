"""Metrics of a latent walking deployment, measured on the simulated robot (base, feet) and its latents."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..drive import DriveAnalysis, phase_lag_deg
from ..layout import Episode
from .gait import (
    circular_mean_spread,
    foot_step_frequencies,
    full_support_fraction,
    raw_touchdown_rate,
    step_frequency,
    swings,
    touchdowns,
)
from .motion import heading_twist, roll_pitch_yaw, toe_heights

#: The metrics :func:`walking_metrics` reports (``None`` where a run is too short to measure them).
MEASURED = ("mean_forward_speed_mps", "mean_lateral_speed_mps", "mean_base_vx_mps", "mean_command_vx_mps",
            "mean_swing_foot_height_m", "mean_swing_apex_m", "step_frequency_hz", "drive_frequency_hz",
            "secondary_dim", "secondary_lag_deg", "final_speed_mps", "final_forward_speed_mps", "lag_deg_per_dim",
            "mean_yaw_rate_radps", "heading_change_deg", "foot_step_frequency_hz", "raw_touchdown_rate_hz",
            "full_support_fraction", "touchdown_phase_deg", "touchdown_spread_deg")


def walking_metrics(episode: Episode, latent: Mapping[str, np.ndarray], drive: DriveAnalysis, *, start_tick: int,
                    settle_s: float = 1.0, requested_ticks: int | None = None) -> dict[str, Any]:
    """Metrics of a deployment over the latent-controlled ticks after ``settle_s`` (see ``metrics.json``).

    ``latent`` holds the run's per-tick ``mu``, ``drive_value`` and ``phase`` from ``start_tick`` on.
    Forward speed is the base velocity along the heading (world frame, yaw only); swing-foot height
    the toe height above the ground averaged over the ticks each foot is out of contact; step
    frequency touchdowns per second per foot; the secondary lag how many degrees the secondary
    latent dimension's μ lags the drive value at the drive's mean frequency (``phase_lag_deg``);
    final speed the base's horizontal displacement over the last second divided by that second;
    heading change the base's unwrapped yaw at the end minus at the start; full-support fraction
    the share of ticks with all four feet down; and, per foot, the drive phase at each touchdown
    (circular mean and circular standard deviation, degrees), which a gait that follows the drive
    keeps tight and a gait running on its own clock spreads over the circle.
    """
    rate = episode.layout.rate_hz
    n = len(episode)
    fall_tick = episode.meta.get("fall_tick")
    a = min(n, start_tick + round(settle_s * rate))
    out: dict[str, Any] = {
        "fell": bool(episode.meta.get("fell")),
        "fall_time_s": None if fall_tick is None else (int(fall_tick) - start_tick) / rate,  # type: ignore[call-overload]
        "fall_reason": episode.meta.get("fall_reason"),
        "duration_s": max(0, n - start_tick) / rate,
        "requested_s": None if requested_ticks is None else (requested_ticks - start_tick) / rate,
        "measured_from_s": (a - start_tick) / rate,
    }
    out |= dict.fromkeys(MEASURED)
    if n - a < rate // 4:
        return out
    out |= _motion(episode, a, n, rate)
    out |= _latent_lags(latent, drive, a - start_tick, rate)
    out |= _touchdown_phases(episode, latent, a, n, start_tick)
    return out


def _touchdown_phases(episode: Episode, latent: Mapping[str, np.ndarray], a: int, n: int,
                      start_tick: int) -> dict[str, Any]:
    """Per foot, the circular mean and spread (degrees) of the drive phase at its touchdowns in ``[a, n)``."""
    phase = np.asarray(latent["phase"], dtype=np.float64)
    means: list[float | None] = []
    spreads: list[float | None] = []
    for t in touchdowns(episode.data["contact"][a:n]):
        k = t + a - start_tick
        stats = circular_mean_spread(phase[k[k < len(phase)]])
        means.append(None if stats is None else math.degrees(stats[0]))
        spreads.append(None if stats is None else math.degrees(stats[1]))
    return {"touchdown_phase_deg": means, "touchdown_spread_deg": spreads}


def _motion(episode: Episode, a: int, n: int, rate: int) -> dict[str, Any]:
    """Speed, swing height and apex, stepping and final speed over ticks ``[a, n)``."""
    out: dict[str, Any] = {}
    seg = slice(a, n)
    vel = heading_twist(episode)
    out["mean_forward_speed_mps"] = float(vel[seg, 0].mean())
    out["mean_lateral_speed_mps"] = float(vel[seg, 1].mean())
    out["mean_base_vx_mps"] = float(episode.data["base_lin_vel"][seg, 0].astype(np.float64).mean())
    out["mean_command_vx_mps"] = float(episode.data["cmd_twist"][seg, 0].astype(np.float64).mean())
    contact = episode.data["contact"][seg]
    heights = toe_heights(episode)[seg]
    air = ~contact
    out["mean_swing_foot_height_m"] = float(heights[air].mean()) if air.any() else 0.0
    apexes = [heights[lo:hi, f].max() for f, pairs in enumerate(swings(contact)) for lo, hi in pairs]
    out["mean_swing_apex_m"] = float(np.mean(apexes)) if apexes else 0.0
    out["step_frequency_hz"] = step_frequency(contact, rate)
    out["foot_step_frequency_hz"] = foot_step_frequencies(contact, rate)
    out["raw_touchdown_rate_hz"] = raw_touchdown_rate(contact, rate)
    out["full_support_fraction"] = full_support_fraction(contact)
    out["mean_yaw_rate_radps"] = float(vel[seg, 2].mean())
    yaw = np.unwrap(roll_pitch_yaw(episode)[seg, 2])
    out["heading_change_deg"] = float(math.degrees(yaw[-1] - yaw[0]))
    last = slice(max(a, n - rate), n)
    pos = episode.data["base_pos"][last].astype(np.float64)
    dt_last = (last.stop - last.start - 1) / rate
    if dt_last > 0:
        disp = pos[-1, :2] - pos[0, :2]
        out["final_speed_mps"] = float(np.hypot(*disp) / dt_last)
        out["final_forward_speed_mps"] = float(vel[last, 0].mean())
    return out


def _latent_lags(latent: Mapping[str, np.ndarray], drive: DriveAnalysis, la: int, rate: int) -> dict[str, Any]:
    """The drive's frequency and how far each latent dimension lags it, from latent step ``la`` on."""
    out: dict[str, Any] = {}
    ph = np.asarray(latent["phase"])[la:]
    if len(ph) < rate // 4:
        return out
    cycles = (ph[-1] - ph[0]) / (2 * math.pi)
    if cycles <= 0.5:
        return out
    f = cycles / ((len(ph) - 1) / rate)
    out["drive_frequency_hz"] = float(f)
    dv = np.asarray(latent["drive_value"])[la:, 0].astype(np.float64)
    mu = np.asarray(latent["mu"])[la:]
    out["lag_deg_per_dim"] = {str(dim): phase_lag_deg(dv, mu[:, dim].astype(np.float64), f, rate)
                              for dim in range(mu.shape[1]) if dim != drive.dim}
    out["secondary_dim"] = drive.secondary_dim
    out["secondary_sign"] = drive.secondary_sign
    if drive.secondary_dim != drive.dim:
        # the lag of the secondary signal, secondary_sign · μ[secondary_dim]
        sec = drive.secondary_sign * mu[:, drive.secondary_dim].astype(np.float64)
        out["secondary_lag_deg"] = phase_lag_deg(dv, sec, f, rate)
    return out
