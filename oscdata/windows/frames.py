"""The control frame of a window: base poses re-expressed relative to the window's first sample."""

from __future__ import annotations

import numpy as np

from ..rotation import matrix_to_rot6d, quat_to_matrix


def to_control_frame(pos: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Base poses ``(B, T, 3)``, ``(B, T, 4)`` in the frame of each window's first sample.

    Returns positions ``(B, T, 3)`` = R0ᵀ(p − p0) and 6-D rotations ``(B, T, 6)`` of R0ᵀR.
    """
    rot = quat_to_matrix(quat)
    r0t = np.swapaxes(rot[:, :1], -1, -2)
    rel_p = np.einsum("bij,btj->bti", r0t[:, 0], pos - pos[:, :1])
    rel_r = r0t @ rot
    return rel_p, matrix_to_rot6d(rel_r)
