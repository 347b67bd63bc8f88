"""Rotations: quaternions (xyzw), rotation matrices, ZYX Euler angles, the 6-D rotation.

Two forms of the same formulas: plain-float functions for the per-tick paths of the simulators
and controllers (they run hundreds of thousands of times, where numpy's call overhead dominates),
and vectorised numpy functions over arrays of ticks for windows and metrics.
"""

from __future__ import annotations

import math

import numpy as np

_atan2 = math.atan2


def quat_rows(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """Row-major rotation matrix (9 floats) of a unit quaternion xyzw."""
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def rpy_of_rows(r: tuple[float, ...] | list[float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (ZYX Euler angles) of a row-major rotation matrix given as 9 floats."""
    return _atan2(r[7], r[8]), math.asin(max(-1.0, min(1.0, -r[6]))), _atan2(r[3], r[0])


def yaw_of_quat(quat: tuple[float, float, float, float] | list[float]) -> float:
    """Heading (yaw about the world z axis) of a unit quaternion xyzw."""
    x, y, z, w = quat
    return _atan2(2.0 * (x * y + z * w), 1.0 - 2.0 * (y * y + z * z))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from xyzw quaternions ``(..., 4)`` (normalised first)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty((*q.shape[:-1], 3, 3), dtype=q.dtype)
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_rpy(m: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw ``(..., 3)`` (ZYX Euler angles) of rotation matrices ``(..., 3, 3)``."""
    roll = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def matrix_to_rot6d(m: np.ndarray) -> np.ndarray:
    """The continuous 6-D rotation (first two columns of the matrix, stacked) ``(..., 6)``."""
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def rot6d_to_matrix(r: np.ndarray) -> np.ndarray:
    """Gram–Schmidt inverse of :func:`matrix_to_rot6d` (works on noisy decoder outputs)."""
    a, b = r[..., :3], r[..., 3:6]
    c0 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(c0 * b, axis=-1, keepdims=True) * c0
    c1 = b / np.linalg.norm(b, axis=-1, keepdims=True)
    c2 = np.cross(c0, c1)
    return np.stack([c0, c1, c2], axis=-1)
