"""Trot expert for the A1: phase clock, Raibert foot placement, swing PD, stance force QP.

Per control tick the expert reads the sensed :class:`~oscdata.sim.quadruped.TickState` and the
commanded twist (v_x, v_y, w_z in the heading frame) and returns a
:class:`~oscdata.sim.quadruped.JointCommand` that the simulator's joint servo evaluates at every
physics step:

- a clock runs the trot (diagonal pairs FR+RL and FL+RR half a cycle apart);
- stance legs produce the ground forces of a small quadratic program over a single-rigid-body model
  (desired base accelerations from PD on height and attitude, twist tracking with a bounded
  position/yaw integral and the command's own rate of change as feed-forward; friction pyramid and
  normal-force bounds that ramp at touchdown and lift-off), mapped to torques by the leg Jacobians;
- swing legs follow a world-frame trajectory from lift-off to a Raibert touchdown point (the hip's
  predicted touchdown position plus half a stance of travel plus velocity feedback) through
  analytic IK and joint PD.

The arithmetic runs on plain floats: it executes at every 400 Hz tick of every dataset episode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .a1_model import JOINT_LOWER, JOINT_UPPER, STAND_JOINTS, TOE_RADIUS, leg_fk, leg_ik, solve3
from .quadruped import JointCommand, TickState
from .stance_qp import GRAVITY, StanceConfig, StanceQP

#: Gait phase offsets per leg (FR FL RR RL): diagonal pairs move together.
TROT_OFFSETS = (0.0, 0.5, 0.5, 0.0)
@dataclass(frozen=True)
class TrotExpertConfig:
    """Gait, placement, gains and QP settings of the trot expert."""

    period_s: float = 0.5
    duty: float = 0.6
    #: Base (trunk CoM) height above the ground (m).
    body_height: float = 0.28
    swing_height: float = 0.08
    #: Touchdown target below the ground (m) so feet land on schedule.
    touchdown_depth: float = 0.01
    #: Raibert velocity-feedback gain (s).
    raibert_gain: float = 0.1
    #: Limit on the feedback part of foot placement (m).
    placement_limit: float = 0.12
    swing_kp: tuple[float, float, float] = (60.0, 60.0, 60.0)
    swing_kd: tuple[float, float, float] = (1.5, 1.5, 1.5)
    stance_kd: tuple[float, float, float] = (0.3, 0.3, 0.3)
    # base acceleration gains (per unit error; the QP applies mass and inertia) beyond the shared ones
    kp_xy: float = 20.0
    #: Bounds of the position reference's lead (m) along and across the heading.
    max_position_error: tuple[float, float] = (0.05, 0.01)
    kp_yaw: float = 40.0
    max_yaw_error: float = 0.1
    #: Fraction of the stance at its start and at its end over which the normal-force bound ramps.
    force_ramp: float = 0.08
    #: Base PD gains shared with the latent tracker, and the stance-force QP.
    stance: StanceConfig = field(default_factory=StanceConfig)

    def __post_init__(self) -> None:
        if self.period_s <= 0:
            raise ConfigError("gait period", self.period_s, "positive (s)")
        if not 0.0 < self.duty < 1.0:
            raise ConfigError("duty factor", self.duty, "in (0, 1)")
        if not 0.15 <= self.body_height <= 0.36:
            raise ConfigError("body height", self.body_height, "inside the A1's range [0.15, 0.36] m")


def _smoothstep(s: float) -> tuple[float, float]:
    """Cubic 0 -> 1 on [0, 1] and its derivative."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class TrotExpert:
    """Clock-driven trot controller; one instance per robot and episode."""

    def __init__(self, config: TrotExpertConfig | None = None, rate_hz: int = 400):
        self.config = config or TrotExpertConfig()
        cfg = self.config
        self.dt = 1.0 / rate_hz
        self.phase = 0.0
        #: Nominal foot xy per leg in the base frame (below the hip, hip offset included).
        self._nominal_xy = [leg_fk(i, *STAND_JOINTS[3 * i : 3 * i + 3])[0][:2] for i in range(4)]
        self._qp = StanceQP(cfg.stance)
        self._swing_start = [(0.0, 0.0, 0.0)] * 4
        self._was_stance = [True] * 4
        self._pos_ref = (0.0, 0.0)
        self._yaw_ref = 0.0
        self._prev_cmd = (0.0, 0.0, 0.0)
        self._started = False
        #: Ground forces (world, leg-major x, y, z) the stance QP asked for at the last tick.
        self.last_forces = [0.0] * 12

    def leg_phases(self, phase: float | None = None) -> list[float]:
        """Each leg's phase in [0, 1): stance for ``[0, duty)``, swing after."""
        ph = self.phase if phase is None else phase
        return [(ph + o) % 1.0 for o in TROT_OFFSETS]

    def reset(self, state: TickState) -> None:
        """Start a new episode from ``state``: phase 0, references at the current pose."""
        self.phase = 0.0
        self._pos_ref = (state.pos[0], state.pos[1])
        self._yaw_ref = state.rpy()[2]
        self._prev_cmd = (0.0, 0.0, 0.0)
        self._was_stance = [True] * 4
        self._started = True

    # control ---------------------------------------------------------------------------------

    def act(self, s: TickState, cmd: Sequence[float] | np.ndarray,
            swing_height: float | None = None) -> JointCommand:
        """The servo command for this tick from the sensed state ``s`` and the commanded twist
        ``cmd`` = (v_x, v_y, w_z) in the heading frame; ``swing_height`` (m) overrides the
        configured swing apex height.

        :attr:`phase` read before ``act`` is this tick's gait phase; ``act`` advances the clock.
        """
        cfg = self.config
        if not self._started:
            self.reset(s)
        vx, vy, wz = float(cmd[0]), float(cmd[1]), float(cmd[2])
        roll, pitch, yaw = s.rpy()
        cy, sy = math.cos(yaw), math.sin(yaw)
        # commanded twist in the world
        vcx, vcy = cy * vx - sy * vy, sy * vx + cy * vy
        wrench = self._wrench(s, vx, vy, wz, vcx, vcy, (roll, pitch, yaw, cy, sy))
        legs = self.leg_phases()
        stance = [ph < cfg.duty for ph in legs]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = s.rot
        px, py, pz = s.pos
        feet = s.feet
        feet_w = [
            (
                px + r00 * feet[3 * i] + r01 * feet[3 * i + 1] + r02 * feet[3 * i + 2],
                py + r10 * feet[3 * i] + r11 * feet[3 * i + 1] + r12 * feet[3 * i + 2],
                pz + r20 * feet[3 * i] + r21 * feet[3 * i + 1] + r22 * feet[3 * i + 2],
            )
            for i in range(4)
        ]
        tau_ff = self._stance_torques(s, legs, stance, feet_w, wrench)
        q_des = list(s.q)
        dq_des = [0.0] * 12
        kp = [0.0] * 12
        kd = [0.0] * 12
        lift = cfg.swing_height if swing_height is None else float(swing_height)
        for i in range(4):
            k = 3 * i
            if stance[i]:
                dq_des[k : k + 3] = self._stance_rates(s, i)
                kd[k : k + 3] = cfg.stance_kd
                self._was_stance[i] = True
                continue
            if self._was_stance[i]:
                self._swing_start[i] = feet_w[i]
                self._was_stance[i] = False
            q_des[k : k + 3], dq_des[k : k + 3] = self._swing_targets(s, i, legs[i], yaw, vcx, vcy, wz, lift)
            kp[k : k + 3] = cfg.swing_kp
            kd[k : k + 3] = cfg.swing_kd
        self.phase = (self.phase + self.dt / cfg.period_s) % 1.0
        return JointCommand(q_des=q_des, dq_des=dq_des, kp=kp, kd=kd, tau_ff=tau_ff)

    def _wrench(self, s: TickState, vx: float, vy: float, wz: float, vcx: float, vcy: float,
                attitude: tuple[float, float, float, float, float]) -> list[float]:
        """The base wrench (world force, torque about the centre of mass) the stance feet should produce:
        twist tracking with the command's rate of change as feed-forward and a bounded position and yaw
        integral, PD on height and on a level attitude."""
        cfg, dt = self.config, self.dt
        st = cfg.stance
        roll, pitch, yaw, cy, sy = attitude
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = s.rot
        px, py, pz = s.pos
        lvx, lvy, lvz = s.lin_w
        wwx, wwy, wwz = s.ang_w
        # the commanded twist's rate of change (feed-forward acceleration)
        pvx, pvy, _ = self._prev_cmd
        dvx, dvy = (vx - pvx) / dt, (vy - pvy) / dt
        self._prev_cmd = (vx, vy, wz)
        afx = cy * dvx - sy * dvy - wz * vcy
        afy = sy * dvx + cy * dvy + wz * vcx

        # bounded position reference (integral action on the velocity error), bounded per heading
        # axis: a small lateral bound keeps a sideways push from being walked back afterwards
        rx_, ry_ = self._pos_ref[0] + vcx * dt, self._pos_ref[1] + vcy * dt
        ex, ey = rx_ - px, ry_ - py
        elon, elat = cy * ex + sy * ey, -sy * ex + cy * ey
        lim_lon, lim_lat = cfg.max_position_error
        if abs(elon) > lim_lon or abs(elat) > lim_lat:
            elon = max(-lim_lon, min(lim_lon, elon))
            elat = max(-lim_lat, min(lim_lat, elat))
            ex, ey = cy * elon - sy * elat, sy * elon + cy * elat
            rx_, ry_ = px + ex, py + ey
        self._pos_ref = (rx_, ry_)
        ax = afx + st.kv_xy * (vcx - lvx) + cfg.kp_xy * ex
        ay = afy + st.kv_xy * (vcy - lvy) + cfg.kp_xy * ey
        az = st.kp_z * (cfg.body_height - pz) - st.kd_z * lvz

        self._yaw_ref += wz * dt
        yaw_err = (self._yaw_ref - yaw + math.pi) % (2.0 * math.pi) - math.pi
        if abs(yaw_err) > cfg.max_yaw_error:
            yaw_err = math.copysign(cfg.max_yaw_error, yaw_err)
            self._yaw_ref = yaw + yaw_err
        # attitude PD in the heading frame (level trunk, heading yaw_ref), back to the world
        whx, why = cy * wwx + sy * wwy, -sy * wwx + cy * wwy
        al_x = -st.kp_roll_pitch * roll - st.kd_roll_pitch * whx
        al_y = -st.kp_roll_pitch * pitch - st.kd_roll_pitch * why
        al_z = cfg.kp_yaw * yaw_err + st.kd_yaw * (wz - wwz)
        awx, awy = cy * al_x - sy * al_y, sy * al_x + cy * al_y
        # torque = R I R^T alpha
        bx = r00 * awx + r10 * awy + r20 * al_z
        by = r01 * awx + r11 * awy + r21 * al_z
        bz = r02 * awx + r12 * awy + r22 * al_z
        i0, i1, i2, i3, i4, i5, i6, i7, i8 = st.inertia
        tx, ty, tz = i0 * bx + i1 * by + i2 * bz, i3 * bx + i4 * by + i5 * bz, i6 * bx + i7 * by + i8 * bz
        m = st.mass
        return [
            m * ax, m * ay, m * (az + GRAVITY),
            r00 * tx + r01 * ty + r02 * tz, r10 * tx + r11 * ty + r12 * tz, r20 * tx + r21 * ty + r22 * tz,
        ]  # fmt: skip

    def _stance_torques(self, s: TickState, legs: list[float], stance: list[bool],
                        feet_w: list[tuple[float, float, float]], wrench: list[float]) -> list[float]:
        """Stance-leg torques ``-Jᵀ Rᵀ f`` of the QP's ground forces (the normal-force bound ramps in
        after touchdown and out before lift-off); also sets :attr:`last_forces`."""
        cfg = self.config
        st, duty = cfg.stance, cfg.duty
        stance_legs = [i for i in range(4) if stance[i]]
        tau_ff = [0.0] * 12
        forces = [0.0] * 12
        if stance_legs:
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = s.rot
            px, py, pz = s.pos
            ox, oy, oz = st.com_offset
            cwx = px + r00 * ox + r01 * oy + r02 * oz
            cwy = py + r10 * ox + r11 * oy + r12 * oz
            cwz = pz + r20 * ox + r21 * oy + r22 * oz
            ramp = cfg.force_ramp * duty
            fz_max = []
            arms = []
            for i in stance_legs:
                edge = min(legs[i], duty - legs[i])
                fz_max.append(st.fz_max * max(edge / ramp, 0.05) if edge < ramp else st.fz_max)
                fw = feet_w[i]
                arms.append((fw[0] - cwx, fw[1] - cwy, fw[2] - cwz))
            sol = self._qp.forces(np.array(arms), np.array(wrench), np.array(fz_max)).tolist()
            for i, (gx, gy, gz) in zip(stance_legs, sol, strict=True):
                forces[3 * i : 3 * i + 3] = (gx, gy, gz)
                # tau = -J^T R^T f: the leg pushes on the ground with -f
                fbx = r00 * gx + r10 * gy + r20 * gz
                fby = r01 * gx + r11 * gy + r21 * gz
                fbz = r02 * gx + r12 * gy + r22 * gz
                j = s.jac[i]
                tau_ff[3 * i] = -(j[0] * fbx + j[3] * fby + j[6] * fbz)
                tau_ff[3 * i + 1] = -(j[1] * fbx + j[4] * fby + j[7] * fbz)
                tau_ff[3 * i + 2] = -(j[2] * fbx + j[5] * fby + j[8] * fbz)
        self.last_forces = forces
        return tau_ff

    @staticmethod
    def _stance_rates(s: TickState, i: int) -> tuple[float, float, float]:
        """Joint rates of stance leg ``i`` that keep its foot still on the ground (the damping's target)."""
        k = 3 * i
        feet = s.feet
        wbx, wby, wbz = s.ang_b
        vbx, vby, vbz = s.lin_b
        fx, fy, fz = feet[k], feet[k + 1], feet[k + 2]
        vfx = -(vbx + wby * fz - wbz * fy)
        vfy = -(vby + wbz * fx - wbx * fz)
        vfz = -(vbz + wbx * fy - wby * fx)
        return solve3(s.jac[i], vfx, vfy, vfz)

    def _swing_targets(self, s: TickState, i: int, leg_phase: float, yaw: float, vcx: float, vcy: float, wz: float,
                       lift: float) -> tuple[list[float], tuple[float, float, float]]:
        """Joint angle and rate targets of swing leg ``i``: its toe on a world-frame path from lift-off to
        a Raibert touchdown point, apex ``lift`` above the ground, through analytic IK."""
        cfg = self.config
        duty = cfg.duty
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = s.rot
        px, py, pz = s.pos
        lvx, lvy, lvz = s.lin_w
        wbx, wby, wbz = s.ang_b
        swing_dur = cfg.period_s * (1.0 - duty)
        ph = (leg_phase - duty) / (1.0 - duty)
        t_left = (1.0 - ph) * swing_dur
        # nominal foot (below the hip) at touchdown, the body moving with the commanded twist
        c2, s2 = math.cos(yaw + wz * t_left), math.sin(yaw + wz * t_left)
        nx, ny = self._nominal_xy[i]
        ux, uy = c2 * nx - s2 * ny, s2 * nx + c2 * ny
        hx = px + vcx * t_left + ux
        hy = py + vcy * t_left + uy
        lim = cfg.placement_limit
        fbx_ = max(-lim, min(lim, cfg.raibert_gain * (lvx - vcx)))
        fby_ = max(-lim, min(lim, cfg.raibert_gain * (lvy - vcy)))
        # half a stance of the hip's travel under the commanded twist, plus feedback
        half_stance = 0.5 * cfg.period_s * duty
        tgx = hx + half_stance * (vcx - wz * uy) + fbx_
        tgy = hy + half_stance * (vcy + wz * ux) + fby_
        sx, sy_, sz = self._swing_start[i]
        # horizontal progress completes a little before touchdown
        hs, dhs = _smoothstep(ph / 0.85)
        rate = 1.0 / (0.85 * swing_dur)
        gx = sx + (tgx - sx) * hs
        gy = sy_ + (tgy - sy_) * hs
        gvx = (tgx - sx) * dhs * rate
        gvy = (tgy - sy_) * dhs * rate
        apex = TOE_RADIUS + lift
        if ph < 0.5:
            zs, dzs = _smoothstep(2.0 * ph)
            gz = sz + (apex - sz) * zs
            gvz = (apex - sz) * dzs * 2.0 / swing_dur
        else:
            end = TOE_RADIUS - cfg.touchdown_depth
            zs, dzs = _smoothstep(2.0 * ph - 1.0)
            gz = apex + (end - apex) * zs
            gvz = (end - apex) * dzs * 2.0 / swing_dur
        # target and its velocity relative to the moving base, in the base frame
        dx, dy, dz = gx - px, gy - py, gz - pz
        bx_ = r00 * dx + r10 * dy + r20 * dz
        by_ = r01 * dx + r11 * dy + r21 * dz
        bz_ = r02 * dx + r12 * dy + r22 * dz
        ex_, ey_, ez_ = gvx - lvx, gvy - lvy, gvz - lvz
        tvx = r00 * ex_ + r10 * ey_ + r20 * ez_ - (wby * bz_ - wbz * by_)
        tvy = r01 * ex_ + r11 * ey_ + r21 * ez_ - (wbz * bx_ - wbx * bz_)
        tvz = r02 * ex_ + r12 * ey_ + r22 * ez_ - (wbx * by_ - wby * bx_)
        qa, qb, qc = leg_ik(i, bx_, by_, bz_)
        k = 3 * i
        q = [min(JOINT_UPPER[k], max(JOINT_LOWER[k], qa)), min(JOINT_UPPER[k + 1], max(JOINT_LOWER[k + 1], qb)),
             min(JOINT_UPPER[k + 2], max(JOINT_LOWER[k + 2], qc))]
        return q, solve3(s.jac[i], tvx, tvy, tvz)


class ExpertController:
    """The trot expert as a :class:`~oscdata.sim.quadruped_rollout.QuadrupedController`, with an optional
    per-tick swing apex height schedule (m; ``None``: the configured height)."""

    def __init__(self, expert: TrotExpert, swing_heights: Sequence[float] | None = None) -> None:
        self.expert = expert
        self.swing_heights = swing_heights

    @property
    def gait_phase(self) -> float:
        """The expert's clock for the coming tick."""
        return self.expert.phase

    def act(self, tick: int, state: TickState, command: Sequence[float]) -> JointCommand:
        """The expert's servo command (see :meth:`TrotExpert.act`)."""
        lift = None if self.swing_heights is None else self.swing_heights[tick]
        return self.expert.act(state, command, lift)

    def observe(self, tick: int, row: np.ndarray) -> None:
        """The expert needs no history."""
