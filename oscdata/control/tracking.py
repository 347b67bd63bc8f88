"""Tracking controllers for decoded walking plans: a whole-body-controller analogue and plain joint PD.

A decoded plan X̂^+ holds the states at the window anchor k−1 and every r ticks after it. Both
trackers read it at the current tick by linear interpolation between the decoder's samples.

:class:`PlanWBC` follows the paper's split: the decoded base motion is tracked by a stance force
quadratic program over a single-rigid-body model (desired base acceleration towards the planned
base velocity and the decoded yaw rate, PD on the decoded base height and on a level attitude,
friction pyramid, normal-force bounds scaled by the predicted contact probability, forces
regularised towards the decoded contact forces), mapped to stance-leg torques by the leg
Jacobians; swing legs track the decoded joint angles with joint PD. Which legs are in stance is
the performance predictor's call (or the decoded normal force's, for models without one). The
planned base velocity is by default the one the decoded stance feet imply (planted feet sweep
backwards in the base frame as the base moves forwards), which stays consistent with the plan
when the drive stops the stepping: the decoded base velocity follows the commanded twist the
decoder is conditioned on even when the decoded feet stand still. Planted feet carry the base
only as far as the legs step, so the planned horizontal velocity and yaw rate are scaled by the
stepping: the fraction of the last ``stepping_ticks`` ticks the feet were off the ground (mean
over the legs, measured contacts), relative to ``stepping_full``. A robot whose feet all stay
down holds its base over them whatever velocity the plan carries (the plan's horizon always
predicts the next lift-off, re-planned away every tick when the drive has stopped).

:class:`JointPD` tracks the decoded joint angles on every leg with PD and adds the decoded joint
torques as feed-forward.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from ..errors import ConfigError, choice
from ..rotation import rot6d_to_matrix
from ..sim.quadruped import JointCommand, TickState
from ..sim.stance_qp import GRAVITY, StanceConfig, StanceQP
from ..windows import WindowSpec

#: Decoded normal force (N) above which a foot counts as in stance for models without a contact predictor.
DECODED_CONTACT_N = 10.0


class TrackingMode(StrEnum):
    """Which tracker follows the decoded plan."""

    #: stance force QP on the decoded base motion, joint PD on the decoded swing-leg angles
    WBC = "wbc"
    #: joint PD on every leg with the decoded torques as feed-forward
    JOINT = "joint"


class VelocitySource(StrEnum):
    """Where the whole-body tracker's planned base velocity comes from."""

    #: the decoded base velocity
    DECODED = "decoded"
    #: the velocity the decoded stance feet imply (planted feet sweep backwards as the base moves)
    FEET = "feet"


def target_columns(spec: WindowSpec) -> dict[str, slice]:
    """Columns of every target field in the decoder's output features (``base_quat`` as its 6-D rotation)."""
    out: dict[str, slice] = {}
    col = 0
    for n in spec.targets:
        w = spec.feature_width(n)
        out[n] = slice(col, col + w)
        col += w
    return out


class PlanReader:
    """Linear interpolation of a decoded plan at a tick offset from its anchor."""

    def __init__(self, spec: WindowSpec) -> None:
        self.stride = spec.stride
        self.last = spec.horizon
        self.cols = target_columns(spec)

    def weights(self, offset: float) -> tuple[int, float]:
        """Sample index j and weight w of ``offset`` ticks after the anchor: (1 − w)·X̂_j + w·X̂_{j+1}."""
        if self.last == 0:
            return 0, 0.0
        j = min(max(int(offset // self.stride), 0), self.last - 1)
        return j, min(max((offset - j * self.stride) / self.stride, 0.0), 1.0)

    def at(self, plan: np.ndarray, name: str, offset: float) -> np.ndarray:
        """Field ``name`` of the plan at ``offset`` ticks after the anchor."""
        j, w = self.weights(offset)
        c = self.cols[name]
        a = plan[j, c]
        return a if self.last == 0 else a + w * (plan[j + 1, c] - a)

    def rate(self, plan: np.ndarray, name: str, offset: float, dt: float, span: int = 0) -> np.ndarray:
        """Time derivative of field ``name`` at ``offset``: the slope between the bracketing samples,
        widened by ``span`` samples on either side (clipped to the plan) to average out decoder noise."""
        if self.last == 0:
            return np.zeros(self.cols[name].stop - self.cols[name].start)
        j, _ = self.weights(offset)
        lo, hi = max(0, j - span), min(self.last, j + 1 + span)
        c = self.cols[name]
        return (plan[hi, c] - plan[lo, c]) / ((hi - lo) * self.stride * dt)


@dataclass(frozen=True)
class TrackingConfig:
    """Gains of both trackers (``mode`` picks one)."""

    mode: TrackingMode = TrackingMode.WBC
    swing_kp: float = 60.0
    swing_kd: float = 1.5
    #: joint PD on stance legs (``joint`` mode); ``wbc`` mode uses ``stance_kd`` only
    stance_kp: float = 20.0
    stance_kd: float = 1.0
    #: scale of the decoded joint torques added as feed-forward (``joint`` mode, and swing legs in ``wbc``)
    feedforward: float = 1.0
    swing_feedforward: float = 0.0
    #: joint angle targets are read this many ticks after the current tick (8 ticks, 20 ms at 400 Hz,
    #: offsets the lag of the joint servo, so the robot's gait phase keeps up with the drive's)
    lead_ticks: float = 8.0
    contact_threshold: float = 0.5
    #: the base velocity target is the decoded velocity this many ticks after the current tick
    velocity_lead_ticks: float = 8.0
    velocity_source: VelocitySource = VelocitySource.FEET
    #: decoder samples either side of the velocity lead the stance-feet slope is taken over
    velocity_span: int = 1
    #: base PD gains and the stance-force QP, shared with the trot expert; the regularisation is the
    #: weight pulling the stance forces towards the decoded contact forces
    stance: StanceConfig = field(default_factory=lambda: StanceConfig(regularisation=1e-3))
    #: measured swing fraction (mean over legs) at and above which the planned base velocity is tracked
    #: in full; below it the velocity target scales with it (0: no scaling) ...
    stepping_full: float = 0.25
    #: ... over this many past ticks
    stepping_ticks: int = 200
    #: heading hold (``wbc``): yaw-angle feedback (1/s²) towards the integral of the commanded ω_z from
    #: the hand-over on, its error bounded by ``max_heading_error`` (rad) as in the trot expert; 0: the
    #: yaw follows the decoded yaw rate alone, and any bias in it turns the robot. The bound keeps the hold
    #: to at most heading_kp · max_heading_error / kd_yaw rad/s of yaw rate: it corrects a drift, it does
    #: not make a turn the plan does not hold
    heading_kp: float = 0.0
    max_heading_error: float = 0.04

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", choice(TrackingMode, self.mode, "tracking mode"))
        object.__setattr__(self, "velocity_source", choice(VelocitySource, self.velocity_source, "velocity source"))
        for name in ("swing_kp", "swing_kd", "stance_kp", "stance_kd", "feedforward", "swing_feedforward",
                     "lead_ticks", "velocity_lead_ticks", "velocity_span", "stepping_full", "stepping_ticks",
                     "heading_kp", "max_heading_error"):
            if getattr(self, name) < 0:
                raise ConfigError(f"tracking setting {name}", getattr(self, name), ">= 0")
        if not 0.0 < self.contact_threshold < 1.0:
            raise ConfigError("contact threshold", self.contact_threshold, "in (0, 1)")


def stance_probability(reader: PlanReader, plan: np.ndarray, contact: np.ndarray | None, offset: float) -> np.ndarray:
    """Per-foot stance probability at ``offset``: the performance predictor's, or 0/1 from the decoded
    normal force when the model has no predictor."""
    if contact is not None:
        j, w = reader.weights(offset)
        if len(contact) == 1:
            return contact[0]
        return contact[j] + w * (contact[j + 1] - contact[j])
    fz = reader.at(plan, "contact_force", offset)[2::3]
    return (fz > DECODED_CONTACT_N).astype(np.float64)


class JointPD:
    """PD on the decoded joint angles and rates plus the decoded torques as feed-forward."""

    def __init__(self, spec: WindowSpec, config: TrackingConfig, rate_hz: float) -> None:
        self.cfg, self.reader, self.dt = config, PlanReader(spec), 1.0 / rate_hz

    def command(self, s: TickState, plan: np.ndarray, contact: np.ndarray | None,
                frame: tuple[np.ndarray, np.ndarray], wz_command: float = 0.0) -> JointCommand:
        """The servo command of the current tick (one tick after the plan's anchor)."""
        cfg, rd = self.cfg, self.reader
        off = 1.0 + cfg.lead_ticks
        q_des = rd.at(plan, "joint_pos", off).tolist()
        dq_des = rd.rate(plan, "joint_pos", off, self.dt).tolist()
        tau_ff = (rd.at(plan, "joint_torque", 1.0) * cfg.feedforward).tolist()
        stance = stance_probability(rd, plan, contact, 1.0) > cfg.contact_threshold
        kp, kd = [], []
        for leg in range(4):
            kp += [cfg.stance_kp if stance[leg] else cfg.swing_kp] * 3
            kd += [cfg.stance_kd if stance[leg] else cfg.swing_kd] * 3
        return JointCommand(q_des, dq_des, kp, kd, tau_ff)


class PlanWBC:
    """Stance force QP on the decoded base motion, joint PD on the decoded swing-leg angles."""

    def __init__(self, spec: WindowSpec, config: TrackingConfig, rate_hz: float) -> None:
        needed = ("joint_pos", "base_lin_vel", "base_ang_vel", "base_pos")
        missing = [n for n in needed if n not in spec.targets]
        if missing:
            raise ConfigError("whole-body tracking", f"a model decoding {list(spec.targets)}",
                              f"a model decoding {', '.join(missing)} too (or use joint tracking)")
        self.cfg, self.reader, self.dt = config, PlanReader(spec), 1.0 / rate_hz
        self.control_frame = spec.control_frame
        self.qp = StanceQP(config.stance)
        self.last_forces = np.zeros((4, 3))
        self._swing: deque[int] = deque()
        self._swing_sum = 0
        self._yaw_ref: float | None = None
        #: the base targets of the last command (planned velocity, height, yaw rate, stepping factor)
        self.last_targets: dict[str, object] = {}

    def _stepping(self, contact: tuple[bool, ...] | list[bool]) -> float:
        """How much of the planned base travel the feet carry: the measured swing fraction over the last
        ``stepping_ticks`` ticks relative to ``stepping_full``, at most 1 (1 until the window is full)."""
        n, full = self.cfg.stepping_ticks, self.cfg.stepping_full
        if full <= 0 or n <= 0:
            return 1.0
        swing = 4 - sum(bool(c) for c in contact)
        self._swing.append(swing)
        self._swing_sum += swing
        if len(self._swing) > n:
            self._swing_sum -= self._swing.popleft()
        if len(self._swing) < n:
            return 1.0
        return min(1.0, self._swing_sum / (4 * n) / full)

    def _heading_error(self, yaw: float, wz_command: float) -> float:
        """The bounded error of the heading hold (0 when it is off), advancing its reference by one tick."""
        cfg = self.cfg
        if cfg.heading_kp <= 0:
            return 0.0
        ref = yaw if self._yaw_ref is None else self._yaw_ref + wz_command * self.dt
        err = (ref - yaw + math.pi) % (2.0 * math.pi) - math.pi
        err = max(-cfg.max_heading_error, min(cfg.max_heading_error, err))
        self._yaw_ref = yaw + err
        return err

    def command(self, s: TickState, plan: np.ndarray, contact: np.ndarray | None,
                frame: tuple[np.ndarray, np.ndarray], wz_command: float = 0.0) -> JointCommand:
        """The servo command of the current tick; ``frame`` is the window's control frame (p0, R0) in the world
        and ``wz_command`` the commanded yaw rate (used by the heading hold only)."""
        cfg, rd, dt = self.cfg, self.reader, self.dt
        st = cfg.stance
        rot = np.array(s.rot).reshape(3, 3)
        pos = np.array(s.pos)
        p0, r0 = frame
        # decoded base height in the world, and the decoded velocity and yaw rate a little ahead
        rel = rd.at(plan, "base_pos", 1.0).astype(np.float64)
        z_plan = float((p0 + r0 @ rel)[2]) if self.control_frame else float(rel[2])
        v_off = 1.0 + cfg.velocity_lead_ticks
        v_plan_b = rd.at(plan, "base_lin_vel", v_off).astype(np.float64)
        if cfg.velocity_source is VelocitySource.FEET and "foot_pos" in rd.cols:
            # the base velocity the decoded stance feet imply: planted feet sweep backwards in the base frame
            planted = stance_probability(rd, plan, contact, v_off) > cfg.contact_threshold
            if planted.any():
                v_feet = rd.rate(plan, "foot_pos", v_off, dt, cfg.velocity_span).reshape(4, 3)[planted]
                v_plan_b = -v_feet.mean(axis=0).astype(np.float64)
        w_plan_b = rd.at(plan, "base_ang_vel", v_off).astype(np.float64)
        if self.control_frame and "base_quat" in rd.cols:
            r_plan = r0 @ rot6d_to_matrix(rd.at(plan, "base_quat", v_off).astype(np.float64))
        else:
            r_plan = rot
        v_plan = r_plan @ v_plan_b
        wz_plan = float((r_plan @ w_plan_b)[2])
        step = self._stepping(s.contact)
        v_plan[:2] *= step
        wz_plan *= step
        lin_w, ang_w = np.array(s.lin_w), np.array(s.ang_w)
        roll, pitch, yaw = s.rpy()
        cy, sy = math.cos(yaw), math.sin(yaw)
        acc = np.array([st.kv_xy * (v_plan[0] - lin_w[0]), st.kv_xy * (v_plan[1] - lin_w[1]),
                        st.kp_z * (z_plan - pos[2]) - st.kd_z * lin_w[2]])
        whx, why = cy * ang_w[0] + sy * ang_w[1], -sy * ang_w[0] + cy * ang_w[1]
        al_x = -st.kp_roll_pitch * roll - st.kd_roll_pitch * whx
        al_y = -st.kp_roll_pitch * pitch - st.kd_roll_pitch * why
        al_z = st.kd_yaw * (wz_plan - ang_w[2]) + cfg.heading_kp * self._heading_error(yaw, wz_command)
        alpha = np.array([cy * al_x - sy * al_y, sy * al_x + cy * al_y, al_z])
        inertia = np.array(st.inertia).reshape(3, 3)
        torque = rot @ (inertia @ (rot.T @ alpha))
        wrench = np.concatenate([st.mass * (acc + np.array([0.0, 0.0, GRAVITY])), torque])

        p_stance = stance_probability(rd, plan, contact, 1.0)
        stance = p_stance > cfg.contact_threshold
        legs = np.flatnonzero(stance)
        forces = np.zeros((4, 3))
        if len(legs):
            com = pos + rot @ np.array(st.com_offset)
            arms = (pos + np.array(s.feet).reshape(4, 3)[legs] @ rot.T) - com
            fz_max = st.fz_max * np.clip((p_stance[legs] - cfg.contact_threshold) / (1.0 - cfg.contact_threshold),
                                         0.05, 1.0)
            prior = (rd.at(plan, "contact_force", 1.0).reshape(4, 3)[legs].astype(np.float64)
                     if "contact_force" in rd.cols else np.zeros((len(legs), 3)))
            forces[legs] = self.qp.forces(arms, wrench, fz_max, prior)
        self.last_forces = forces
        self.last_targets = {"v_plan": v_plan, "z_plan": z_plan, "wz_plan": wz_plan, "stepping": step}
        return self._leg_servo(s, plan, stance, forces, rot, step)

    def _leg_servo(self, s: TickState, plan: np.ndarray, stance: np.ndarray, forces: np.ndarray, rot: np.ndarray,
                   step: float) -> JointCommand:
        """Stance legs: torques of the QP forces, joint rates of the base's (stepping-scaled) travel over the
        foot; swing legs: PD on the decoded joint angles ``lead_ticks`` ahead."""
        cfg, rd, dt = self.cfg, self.reader, self.dt
        q_des = list(s.q)
        dq_des = [0.0] * 12
        kp = [0.0] * 12
        kd = [0.0] * 12
        tau_ff = [0.0] * 12
        q_plan = rd.at(plan, "joint_pos", 1.0 + cfg.lead_ticks)
        dq_plan = rd.rate(plan, "joint_pos", 1.0 + cfg.lead_ticks, dt)
        tau_plan = rd.at(plan, "joint_torque", 1.0) if "joint_torque" in rd.cols else np.zeros(12)
        for leg in range(4):
            k = 3 * leg
            if stance[leg]:
                f_b = rot.T @ forces[leg]
                jac = np.array(s.jac[leg]).reshape(3, 3)
                tau_ff[k:k + 3] = (-(jac.T @ f_b)).tolist()
                # stance-leg joint rates come from the base's travel over the foot
                dq_des[k:k + 3] = (step * dq_plan[k:k + 3]).tolist()
                kd[k:k + 3] = [cfg.stance_kd] * 3
            else:
                q_des[k:k + 3] = q_plan[k:k + 3].tolist()
                dq_des[k:k + 3] = dq_plan[k:k + 3].tolist()
                kp[k:k + 3] = [cfg.swing_kp] * 3
                kd[k:k + 3] = [cfg.swing_kd] * 3
                tau_ff[k:k + 3] = (tau_plan[k:k + 3] * cfg.swing_feedforward).tolist()
        return JointCommand(q_des, dq_des, kp, kd, tau_ff)


def make_tracker(spec: WindowSpec, config: TrackingConfig, rate_hz: float) -> JointPD | PlanWBC:
    """The tracker ``config.mode`` names."""
    return PlanWBC(spec, config, rate_hz) if config.mode is TrackingMode.WBC else JointPD(spec, config, rate_hz)
