"""Panda kinematics on MuJoCo: forward kinematics and damped-least-squares IK in the robot base frame.

The kinematic model is robosuite's Panda with its default mount and Panda gripper, the same
composition the reach environment simulates; the end effector is the gripper's ``grip_site``
(between the fingertips). IK runs on its own ``MjData``, never on a simulation's state.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from enum import StrEnum
from functools import lru_cache
from typing import Any

import mujoco
import numpy as np

from ..errors import ConfigError, OscError, choice
from ..layout.arm import URDF_JOINT_NAMES

BASE_BODY = "robot0_base"
GRIP_SITE = "gripper0_right_grip_site"
ARM_JOINTS = URDF_JOINT_NAMES
#: robosuite's Panda home configuration (rad).
HOME_QPOS = np.array([0.0, np.pi / 16.0, 0.0, -np.pi / 2.0 - np.pi / 3.0, 0.0, np.pi - 0.2, np.pi / 4.0])
#: Gripper orientation held by the expert and targeted by IK, columns = grip-site axes in the base
#: frame: fingers open along base y, approach axis (site z) straight down; the yaw of the home pose.
GRIPPER_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def import_robosuite_quietly() -> None:
    """Import robosuite with its import-time banner warnings silenced and its logger at WARNING."""
    logger = logging.getLogger("robosuite_logs")
    was_disabled = logger.disabled
    logger.disabled = True
    try:
        import robosuite  # noqa: F401
    finally:
        logger.disabled = was_disabled
    logger.setLevel(logging.WARNING)
    for handler in logger.handlers:
        handler.setLevel(logging.WARNING)


@lru_cache(maxsize=1)
def panda_model() -> mujoco.MjModel:
    """The robot-only MuJoCo model (Panda + mount + gripper, base at the origin), built once per process."""
    import_robosuite_quietly()
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.robots import create_robot

    robot = create_robot("Panda", idn=0)
    robot.add_base(base=robot_base_factory(robot.default_base, idn=0))
    robot.update_joints()
    robot.update_actuators()
    robot.add_gripper(gripper_factory(robot.default_gripper["right"], idn="0_right"), robot.eef_name["right"])
    return robot.get_model(mode="mujoco")


def orientation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, same frame as the inputs) that turns ``current`` into ``target``."""
    qt = np.empty(4)
    qc = np.empty(4)
    mujoco.mju_mat2Quat(qt, np.ascontiguousarray(target, dtype=np.float64).ravel())
    mujoco.mju_mat2Quat(qc, np.ascontiguousarray(current, dtype=np.float64).ravel())
    local = np.empty(3)
    mujoco.mju_subQuat(local, qt, qc)  # expressed in the current frame
    return current @ local


class IKMetric(StrEnum):
    """The metric of the IK's joint steps."""

    #: the joint-space inertia: the dynamically consistent inverse the expert's OSC controller uses
    MASS = "mass"
    #: the identity: plain damped least squares
    JOINT = "joint"


@dataclass(frozen=True)
class IKSettings:
    """Damped-least-squares IK settings (see :meth:`PandaKinematics.ik`)."""

    metric: IKMetric = IKMetric.MASS
    path_steps: int = 20
    pos_tol: float = 1e-4
    ori_tol: float = 2e-3
    max_iters: int = 300
    waypoint_iters: int = 10
    damping: float = 1e-2
    ori_weight: float = 0.3
    nullspace_gain: float = 0.05
    max_step: float = 0.2
    limit_margin: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "metric", choice(IKMetric, self.metric, "IK metric"))
        if self.path_steps < 1:
            raise ConfigError("IK path_steps", self.path_steps, ">= 1")


@dataclass(frozen=True)
class IKResult:
    """An IK solution: joint angles and how well they meet the goal."""

    q: np.ndarray
    pos_error: float
    ori_error: float
    iterations: int
    converged: bool
    within_limits: bool

    @property
    def ok(self) -> bool:
        """Converged and inside the joint limits."""
        return self.converged and self.within_limits


class PandaKinematics:
    """Forward and inverse kinematics of the Panda grip site in the robot base frame.

    ``model`` may be any MuJoCo model containing robosuite's Panda (``robot0_*`` joints, the
    ``gripper0_right_grip_site`` site), e.g. a reach environment's; by default the robot-only model.
    """

    def __init__(self, model: mujoco.MjModel | None = None):
        self.model = panda_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        m = self.model
        try:
            joint_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
            self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRIP_SITE)
            self._base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        except ValueError as exc:
            raise OscError(f"MuJoCo model lacks the Panda: {exc}") from None
        if min(joint_ids + [self._site, self._base]) < 0:
            raise OscError("MuJoCo model lacks the Panda joints, grip site or base body")
        self._qadr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._dadr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        self.lower = m.jnt_range[joint_ids, 0].copy()
        self.upper = m.jnt_range[joint_ids, 1].copy()
        self._jacp = np.zeros((3, m.nv))
        self._jacr = np.zeros((3, m.nv))
        self._full_m = np.zeros((m.nv, m.nv))
        mujoco.mj_kinematics(m, self.data)
        self._base_pos = self.data.xpos[self._base].copy()
        self._base_rot = self.data.xmat[self._base].reshape(3, 3).copy()

    def _set(self, q: np.ndarray) -> None:
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def _site_pose(self) -> tuple[np.ndarray, np.ndarray]:
        rt = self._base_rot.T
        pos = rt @ (self.data.site_xpos[self._site] - self._base_pos)
        rot = rt @ self.data.site_xmat[self._site].reshape(3, 3)
        return pos, rot

    def within_limits(self, q: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether every joint angle lies inside its range."""
        q = np.asarray(q, dtype=np.float64)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Grip-site position (base frame) for joint angles ``(7,)`` or ``(n, 7)``: shape ``(3,)`` or ``(n, 3)``."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1:] != (7,) or q.ndim > 2:
            raise OscError(f"forward kinematics wants joint angles of shape (7,) or (n, 7), got {q.shape}")
        rows = np.atleast_2d(q)
        out = np.empty((len(rows), 3))
        for i, qi in enumerate(rows):
            self._set(qi)
            out[i] = self._site_pose()[0]
        return out[0] if q.ndim == 1 else out

    def fk_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grip-site position ``(3,)`` and rotation matrix ``(3, 3)`` in the base frame for one configuration."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (7,):
            raise OscError(f"fk_pose wants joint angles of shape (7,), got {q.shape}")
        self._set(q)
        return self._site_pose()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Grip-site Jacobian ``(6, 7)`` (linear rows first) in the base frame."""
        self._set(np.asarray(q, dtype=np.float64))
        return self._jacobian()

    def _jacobian(self) -> np.ndarray:
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self._site)
        rt = self._base_rot.T
        return np.vstack([rt @ self._jacp[:, self._dadr], rt @ self._jacr[:, self._dadr]])

    def _mass(self) -> np.ndarray:
        mujoco.mj_makeM(self.model, self.data)  # needs mj_comPos, which _jacobian ran
        mujoco.mj_fullM(self.model, self._full_m, self.data.qM)
        return self._full_m[np.ix_(self._dadr, self._dadr)]

    def ik(self, goal_pos: np.ndarray, q_start: np.ndarray | None = None,
           orientation: np.ndarray | None = GRIPPER_DOWN, settings: IKSettings | None = None,
           **overrides: Any) -> IKResult:
        """Joint angles that put the grip site at ``goal_pos`` (base frame, m), starting from ``q_start``.

        Damped least squares on the position error and, unless ``orientation`` is None, the weighted
        orientation error to that base-frame rotation matrix (default: gripper pointing down), with
        every iterate clipped to the joint limits (less ``limit_margin``). The redundancy is resolved
        as the expert's OSC controller resolves it, so the answer is where the expert's arm comes to
        rest: with the ``mass`` metric steps use the joint-space inertia as metric (the dynamically
        consistent inverse of OSC), the null space pulls towards ``q_start`` (as OSC's null-space
        term pulls towards the initial joints), and the goal is approached along the straight line
        from the start position in ``path_steps`` waypoints. The ``joint`` metric and ``path_steps=1``
        give plain DLS jumping to the goal. ``overrides`` replace single :class:`IKSettings` fields.
        """
        cfg = replace(settings or IKSettings(), **overrides)
        goal = np.asarray(goal_pos, dtype=np.float64)
        if goal.shape != (3,) or not np.isfinite(goal).all():
            raise OscError(f"IK goal must be a finite 3-vector, got {goal_pos!r}")
        q0 = HOME_QPOS.copy() if q_start is None else np.asarray(q_start, dtype=np.float64).copy()
        if q0.shape != (7,) or not np.isfinite(q0).all():
            raise OscError(f"IK start configuration must be 7 finite joint angles, got shape {q0.shape}")
        lo = self.lower + cfg.limit_margin
        hi = self.upper - cfg.limit_margin
        q_ref = np.clip(q0, lo, hi)
        q = q_ref.copy()
        rows = 3 if orientation is None else 6
        weights = np.array([1.0, 1.0, 1.0, cfg.ori_weight, cfg.ori_weight, cfg.ori_weight])[:rows]
        lam2 = cfg.damping**2 * np.eye(rows)
        start = self.fk(q)
        iterations = 0
        pos_err = ori_err = np.inf
        for j in range(1, cfg.path_steps + 1):
            target = start + (goal - start) * (j / cfg.path_steps)
            budget = cfg.max_iters if j == cfg.path_steps else cfg.waypoint_iters
            for n in range(budget + 1):
                pos_err, ori_err, err = self._pose_error(q, target, orientation, weights)
                if (pos_err < cfg.pos_tol and ori_err < cfg.ori_tol) or n == budget:
                    break
                q = np.clip(q + self._dls_step(q, q_ref, err, weights, lam2, cfg), lo, hi)
                iterations += 1
        converged = pos_err < cfg.pos_tol and ori_err < cfg.ori_tol
        return IKResult(q, pos_err, ori_err, iterations, converged, self.within_limits(q))

    def _pose_error(self, q: np.ndarray, target: np.ndarray, orientation: np.ndarray | None,
                    weights: np.ndarray) -> tuple[float, float, np.ndarray]:
        """Position and orientation error norms at ``q`` and the weighted error vector."""
        self._set(q)
        pos, rot = self._site_pose()
        e_p = target - pos
        pos_err = float(np.linalg.norm(e_p))
        if orientation is None:
            return pos_err, 0.0, e_p
        e_o = orientation_error(orientation, rot)
        return pos_err, float(np.linalg.norm(e_o)), np.concatenate([e_p, e_o]) * weights

    def _dls_step(self, q: np.ndarray, q_ref: np.ndarray, err: np.ndarray, weights: np.ndarray, lam2: np.ndarray,
                  cfg: IKSettings) -> np.ndarray:
        """One damped-least-squares step at ``q`` (the state :meth:`_pose_error` just set), with the
        null-space pull towards ``q_ref`` and the step bound."""
        rows = len(weights)
        jac = self._jacobian()[:rows] * weights[:, None]
        wjt = np.linalg.solve(self._mass(), jac.T) if cfg.metric is IKMetric.MASS else jac.T
        gram = jac @ wjt
        dq = wjt @ np.linalg.solve(gram + lam2, err)
        null = np.eye(7) - wjt @ np.linalg.pinv(gram) @ jac
        dq += null @ (cfg.nullspace_gain * (q_ref - q))
        step = float(np.max(np.abs(dq)))
        if step > cfg.max_step:
            dq *= cfg.max_step / step
        return dq


@lru_cache(maxsize=1)
def default_kinematics() -> PandaKinematics:
    """A process-wide :class:`PandaKinematics` on the robot-only model."""
    return PandaKinematics()


def forward_kinematics(q: np.ndarray) -> np.ndarray:
    """Grip-site position in the robot base frame (m) for joint angles ``(7,)`` or ``(n, 7)``."""
    return default_kinematics().fk(q)


def solve_ik(goal_pos: np.ndarray, q_start: np.ndarray | None = None, **kwargs: object) -> IKResult:
    """Goal joint angles for ``goal_pos`` (base frame) from ``q_start`` (default home); see ``PandaKinematics.ik``."""
    return default_kinematics().ik(goal_pos, q_start, **kwargs)
