"""Metrics of open-loop latent reaches, measured on the simulated arm: per goal and over a set of goals."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control.reaching import ReachPlan
from ..errors import OscError
from ..layout.arm import ARM


def goal_distance(ee_pos: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Grip-site distance to the goal per tick ``(T,)`` (m)."""
    return np.linalg.norm(ee_pos - goal, axis=1)


def reach_goal_metrics(plan: ReachPlan, joint_pos: np.ndarray, ee_pos: np.ndarray, speeds: np.ndarray, *,
                       index: int, settle_ticks: int, success_radius: float, velocity_limits: np.ndarray,
                       peak_speed_ratio: float, min_limit_margin: float, table_contacts: int) -> dict[str, Any]:
    """One reach: final error and speed after the settle ticks, the plan's own errors, and the limit checks
    (``joint_pos``, ``ee_pos``, ``speeds`` per tick as simulated; the environment's peak speed ratio,
    smallest joint-limit margin and table contacts over every physics step)."""
    final_error = float(goal_distance(ee_pos, plan.goal)[-1])
    first = plan.commands[1] - joint_pos[0]
    return {
        "index": index,
        "goal": plan.goal.tolist(),
        "start_qpos": joint_pos[0].tolist(),
        "final_error_m": final_error,
        "success": bool(final_error < success_radius),
        "success_radius_m": success_radius,
        "final_speed_mps": float(speeds[-1]),
        "decoded_goal_error_m": plan.decoded_goal_error_m,
        "ik_goal_error_m": plan.ik_error_m,
        "horizon": plan.horizon,
        "requested_horizon": plan.requested_horizon,
        "settle_ticks": settle_ticks,
        "ticks": len(speeds),
        "joint_limits_respected": bool(min_limit_margin >= 0.0),
        "min_joint_limit_margin_rad": min_limit_margin,
        "velocity_limits_respected": bool(peak_speed_ratio <= 1.0),
        "peak_speed_ratio": peak_speed_ratio,
        "commanded_speed_ratio": plan.commanded_speed_ratio,
        "first_target_jump_rad": float(np.max(np.abs(plan.commands[0] - joint_pos[0]))),
        "first_step_rad": float(np.max(np.abs(first))),
        "first_step_speed_ratio": float(np.max(np.abs(first) / ARM.dt / velocity_limits)),
        "decoded_start_offset_rad": plan.decoded_start_offset_rad,
        "clipped_ticks": plan.clipped_ticks,
        "table_contacts": table_contacts,
    }


def summarize(per_goal: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate per-goal metrics (success rate, error percentiles, whether every limit held)."""
    if not per_goal:
        raise OscError("no deployments to summarise")
    err = np.array([m["final_error_m"] for m in per_goal])
    dec = np.array([m["decoded_goal_error_m"] for m in per_goal])
    horizons = [m["horizon"] for m in per_goal]

    def pct(a: np.ndarray) -> dict[str, float]:
        return {"median": float(np.median(a)), "mean": float(a.mean()), "p90": float(np.percentile(a, 90)),
                "max": float(a.max())}

    return {
        "goals_total": len(per_goal),
        "success_rate": float(np.mean([m["success"] for m in per_goal])),
        "success_radius_m": per_goal[0]["success_radius_m"],
        "final_error_m": pct(err),
        "decoded_goal_error_m": pct(dec),
        "joint_limits_respected": all(m["joint_limits_respected"] for m in per_goal),
        "velocity_limits_respected": all(m["velocity_limits_respected"] for m in per_goal),
        "min_joint_limit_margin_rad": min(m["min_joint_limit_margin_rad"] for m in per_goal),
        "peak_speed_ratio": max(m["peak_speed_ratio"] for m in per_goal),
        "first_target_jump_rad": max(m["first_target_jump_rad"] for m in per_goal),
        "first_step_speed_ratio": max(m["first_step_speed_ratio"] for m in per_goal),
        "decoded_start_offset_rad": pct(np.array([m["decoded_start_offset_rad"] for m in per_goal])),
        "clipped_ticks": sum(m["clipped_ticks"] for m in per_goal),
        "table_contacts": sum(m["table_contacts"] for m in per_goal),
        "horizon": {"min": min(horizons), "max": max(horizons), "mean": float(np.mean(horizons))},
        "goals": per_goal,
    }
