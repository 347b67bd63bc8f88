"""Base and foot motion of logged quadruped episodes: the heading-frame twist, roll and pitch, toe heights."""

from __future__ import annotations

import numpy as np

from ..layout import Episode
from ..rotation import matrix_rpy, quat_to_matrix
from ..sim.a1_model import TOE_RADIUS


def base_rotation(episode: Episode) -> np.ndarray:
    """Base-to-world rotation matrices ``(T, 3, 3)`` of every tick (float64)."""
    return quat_to_matrix(episode.data["base_quat"].astype(np.float64))


def heading_twist(episode: Episode) -> np.ndarray:
    """The measured base twist in the command's terms, per tick ``(T, 3)``: v_x and v_y in the heading
    frame (the world frame turned by the base's yaw only) and the world yaw rate ω_z."""
    rot = base_rotation(episode)
    v_w = np.einsum("tij,tj->ti", rot, episode.data["base_lin_vel"].astype(np.float64))
    w_w = np.einsum("tij,tj->ti", rot, episode.data["base_ang_vel"].astype(np.float64))
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * v_w[:, 0] + s * v_w[:, 1], -s * v_w[:, 0] + c * v_w[:, 1], w_w[:, 2]], axis=1)


def roll_pitch_yaw(episode: Episode) -> np.ndarray:
    """Roll, pitch and yaw of the base per tick ``(T, 3)`` (ZYX Euler angles, rad)."""
    return matrix_rpy(base_rotation(episode))


def toe_heights(episode: Episode) -> np.ndarray:
    """Height of each toe's lowest point above the ground ``(T, 4)`` (0 when it touches)."""
    rot = base_rotation(episode)
    feet = episode.data["foot_pos"].astype(np.float64)
    z = episode.data["base_pos"][:, None, 2].astype(np.float64) + np.einsum("tj,tfj->tf", rot[:, 2], feet)
    return z - TOE_RADIUS
