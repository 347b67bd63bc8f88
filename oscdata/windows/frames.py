"""Rotation helpers for the control frame: quaternions, rotation matrices, 6-D rotations."""

from __future__ import annotations

import numpy as np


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


def to_control_frame(pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base poses ``(B, T, 3)``, ``(B, T, 4)`` in the frame of each window's first sample.

    Returns positions ``(B, T, 3)`` = R0ᵀ(p − p0) and 6-D rotations ``(B, T, 6)`` of R0ᵀR.
    """
    rot = quat_to_matrix(quat)
    r0t = np.swapaxes(rot[:, :1], -1, -2)
    rel_p = np.einsum("bij,btj->bti", r0t[:, 0], pos - pos[:, :1])
    rel_r = r0t @ rot
    return rel_p, matrix_to_rot6d(rel_r)
