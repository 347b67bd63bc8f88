"""The Unitree A1 as pybullet_data's URDF describes it: joint and link indices, limits, geometry, and
the analytic leg kinematics (forward, inverse, Jacobian) in the base frame.

The base frame has its origin at the trunk centre of mass (what ``base_pos`` logs) and the axes
of the URDF trunk link (x forward, y left, z up); see :mod:`oscdata.sim.quadruped`. The
arithmetic runs at every 400 Hz tick: forward kinematics on plain floats (the simulator's state
reads call it), inverse kinematics and the 3×3 solve compiled (the expert's compiled control tick
calls them; they are callable from Python as well).
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: Motor joint indices, legs FR FL RR RL, joints hip / thigh / calf.
MOTOR_JOINTS = (1, 3, 4, 6, 8, 9, 11, 13, 14, 16, 18, 19)
#: Toe link indices in leg order.
TOE_LINKS = (5, 10, 15, 20)
#: Calf link indices: the only links besides the toes allowed to touch the ground.
CALF_LINKS = (4, 9, 14, 19)
TOE_RADIUS = 0.02
#: Torque limits from the URDF (N*m) in joint order.
TORQUE_LIMITS = (20.0, 55.0, 55.0) * 4
#: Joint position limits from the URDF (rad).
JOINT_LOWER = (-0.802851455917, -1.0471975512, -2.69653369433) * 4
JOINT_UPPER = (0.802851455917, 4.18879020479, -0.916297857297) * 4
#: Hip joint positions in the URDF trunk frame, leg order.
HIP_URDF = ((0.183, -0.047, 0.0), (0.183, 0.047, 0.0), (-0.183, -0.047, 0.0), (-0.183, 0.047, 0.0))
#: Trunk centre of mass in the URDF trunk frame (the base frame origin).
TRUNK_COM_URDF = (0.012731, 0.002186, 0.000515)
HIP_OFFSET = 0.08505
THIGH_LENGTH = 0.2
CALF_LENGTH = 0.2
#: +1 for left legs, -1 for right legs (sign of the hip offset along y).
LEG_SIDE = (-1.0, 1.0, -1.0, 1.0)
#: Nominal standing joint angles (hip, thigh, calf) per leg.
STAND_JOINTS = (0.0, 0.8, -1.6) * 4
#: Whole-robot mass from the URDF (kg).
ROBOT_MASS = 12.458
#: Hip joint positions in the base frame (origin at the trunk CoM).
HIP_BASE = tuple(tuple(h - c for h, c in zip(hip, TRUNK_COM_URDF, strict=True)) for hip in HIP_URDF)

_L1, _L2, _L3 = HIP_OFFSET, THIGH_LENGTH, CALF_LENGTH
_sin, _cos, _atan2, _sqrt, _acos = math.sin, math.cos, math.atan2, math.sqrt, math.acos


def leg_fk(leg: int, q0: float, q1: float, q2: float) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    """Toe position of ``leg`` in the base frame and its Jacobian (row-major 3x3, d p_i / d q_j)."""
    hx, hy, hz = HIP_BASE[leg]
    y = LEG_SIDE[leg] * _L1
    s0, c0 = _sin(q0), _cos(q0)
    s1, c1 = _sin(q1), _cos(q1)
    s12, c12 = _sin(q1 + q2), _cos(q1 + q2)
    x = -_L2 * s1 - _L3 * s12
    z = -_L2 * c1 - _L3 * c12
    pos = (hx + x, hy + y * c0 - z * s0, hz + y * s0 + z * c0)
    # d(x, z)/dq1 = (z, -x), d(x, z)/dq2 = (-l3 c12, l3 s12), rotated by the hip roll q0
    dz2 = _L3 * s12
    jac = (0.0, z, -_L3 * c12, -y * s0 - z * c0, x * s0, -dz2 * s0, y * c0 - z * s0, -x * c0, dz2 * c0)
    return pos, jac


@numba.njit(cache=True, nogil=True)
def leg_ik(leg: int, px: float, py: float, pz: float) -> tuple[float, float, float]:
    """Joint angles of ``leg`` that put its toe at ``(px, py, pz)`` (base frame), knee bent back.

    Targets out of reach are pulled onto the reachable shell, so the result is always finite.
    """
    hx, hy, hz = HIP_BASE[leg]
    dx, dy, dz = px - hx, py - hy, pz - hz
    y = LEG_SIDE[leg] * _L1
    r_yz2 = max(dy * dy + dz * dz, _L1 * _L1 + 1e-6)
    z = -_sqrt(r_yz2 - _L1 * _L1)
    q0 = _atan2(dz, dy) - _atan2(z, y)
    q0 = (q0 + math.pi) % (2.0 * math.pi) - math.pi
    reach2 = min(max(dx * dx + z * z, 0.0025), (_L2 + _L3 - 1e-4) ** 2)
    cos_knee = (reach2 - _L2 * _L2 - _L3 * _L3) / (2.0 * _L2 * _L3)
    q2 = -_acos(min(1.0, max(-1.0, cos_knee)))
    a = _L2 + _L3 * _cos(q2)
    b = _L3 * _sin(q2)
    q1 = _atan2(-dx, -z) - _atan2(b, a)
    return q0, q1, q2


@numba.njit(cache=True, nogil=True)
def solve3(m: np.ndarray, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
    """Solve the 3x3 system ``m @ x = v`` (``m`` row-major, 9 values); zeros when ``m`` is singular."""
    a, b, c, d, e, f, g, h, i = m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    if abs(det) < 1e-9:
        return 0.0, 0.0, 0.0
    inv = 1.0 / det
    return (
        (co0 * vx + (c * h - b * i) * vy + (b * f - c * e) * vz) * inv,
        (co1 * vx + (a * i - c * g) * vy + (c * d - a * f) * vz) * inv,
        (co2 * vx + (b * g - a * h) * vy + (a * e - b * d) * vz) * inv,
    )


def leg_forward_kinematics(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Toe positions (4, 3, base frame) and Jacobians (4, 3, 3) for joint angles ``q`` (4, 3)."""
    q = np.asarray(q, dtype=float).reshape(4, 3)
    out = [leg_fk(i, *q[i]) for i in range(4)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out]).reshape(4, 3, 3)


def leg_inverse_kinematics(pos: np.ndarray) -> np.ndarray:
    """Joint angles (4, 3) that put the toes at ``pos`` (4, 3, base frame)."""
    pos = np.asarray(pos, dtype=float).reshape(4, 3)
    return np.array([leg_ik(i, *pos[i]) for i in range(4)])
