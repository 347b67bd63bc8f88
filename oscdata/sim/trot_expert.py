"""Trot expert for the A1: phase clock, Raibert foot placement, swing PD, stance force QP.

Per control tick the expert reads the sensed :class:`~oscdata.sim.quadruped.TickState` and the
commanded twist (v_x, v_y, w_z in the heading frame) and returns a
:class:`~oscdata.sim.quadruped.JointCommand` that the simulator's joint servo evaluates at every
physics step:

- a clock runs the trot (diagonal pairs FR+RL and FL+RR half a cycle apart);
- stance legs produce the ground forces of a small quadratic program over a single-rigid-body model
  (:mod:`~oscdata.sim.stance_qp`: desired base accelerations from PD on height and attitude, twist
  tracking with a bounded position/yaw integral and the command's own rate of change as
  feed-forward; friction pyramid and normal-force bounds that ramp at touchdown and lift-off),
  mapped to torques by the leg Jacobians;
- swing legs follow a world-frame trajectory from lift-off to a Raibert touchdown point (the hip's
  predicted touchdown position plus half a stance of travel plus velocity feedback) through
  analytic IK and joint PD.

The tick is compiled (:func:`_tick`, numba): it runs at every 400 Hz tick of every dataset
episode, and in Python its float arithmetic and the QP's array handling cost as much as the
physics. The expert's memory between ticks (clock, references, swing start points) is a small
array the kernel updates in place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numba
import numpy as np

from ..errors import ConfigError
from .a1_model import JOINT_LOWER, JOINT_UPPER, STAND_JOINTS, TOE_RADIUS, leg_fk, leg_ik, solve3
from .quadruped import JointCommand, TickState
from .stance_qp import GRAVITY, StanceConfig, stance_forces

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


# the configuration as the compiled tick reads it: one flat array, these offsets
_G_DT = 0
_G_PERIOD_S = 1
_G_DUTY = 2
_G_BODY_HEIGHT = 3
_G_TOUCHDOWN_DEPTH = 4
_G_RAIBERT_GAIN = 5
_G_PLACEMENT_LIMIT = 6
_G_KP_XY = 7
_G_MAX_LON = 8
_G_MAX_LAT = 9
_G_KP_YAW = 10
_G_MAX_YAW_ERROR = 11
_G_FORCE_RAMP = 12
_G_KV_XY = 13
_G_KP_Z = 14
_G_KD_Z = 15
_G_KP_ROLL_PITCH = 16
_G_KD_ROLL_PITCH = 17
_G_KD_YAW = 18
_G_FRICTION = 19
_G_FZ_MIN = 20
_G_FZ_MAX = 21
_G_REGULARISATION = 22
_G_MASS = 23
_G_SWING_KP = 24
_G_SWING_KD = 27
_G_STANCE_KD = 30
_G_WEIGHTS = 33
_G_INERTIA = 39
_G_COM = 48
_G_NOMINAL = 51
_GAINS = 59

def _gains(cfg: TrotExpertConfig, dt: float) -> np.ndarray:
    st = cfg.stance
    # nominal foot xy per leg in the base frame (below the hip, hip offset included)
    nominal = [v for i in range(4) for v in leg_fk(i, *STAND_JOINTS[3 * i: 3 * i + 3])[0][:2]]
    values = (dt, cfg.period_s, cfg.duty, cfg.body_height, cfg.touchdown_depth, cfg.raibert_gain, cfg.placement_limit,
              cfg.kp_xy, *cfg.max_position_error, cfg.kp_yaw, cfg.max_yaw_error, cfg.force_ramp, st.kv_xy, st.kp_z,
              st.kd_z, st.kp_roll_pitch, st.kd_roll_pitch, st.kd_yaw, st.friction, st.fz_min, st.fz_max,
              st.regularisation, st.mass, *cfg.swing_kp, *cfg.swing_kd, *cfg.stance_kd, *st.wrench_weights, *st.inertia,
              *st.com_offset, *nominal)
    if len(values) != _GAINS:
        raise RuntimeError("the expert's gain layout is out of step with its configuration")
    return np.array(values, dtype=np.float64)


# the sensed state as the compiled tick reads it: TickState's fields, packed
_ROT, _POS, _LIN_W, _ANG_W, _LIN_B, _ANG_B, _FEET, _JAC, _Q = 0, 9, 12, 15, 18, 21, 24, 36, 72
_STATE = 84
# the expert's memory: clock, position and yaw references, previous command, swing start points, stance flags
_PHASE, _POS_REF, _YAW_REF, _PREV_CMD, _SWING_START, _WAS_STANCE = 0, 1, 3, 4, 7, 19
_MEMORY = 23
# the command: q_des, dq_des, kp, kd, tau_ff, then the stance forces (world)
_OUT = 72


@numba.njit(cache=True, nogil=True)
def _pack(rot: tuple, pos: tuple, lin_w: tuple, ang_w: tuple, lin_b: tuple, ang_b: tuple, feet: tuple, jac: tuple,
          q: tuple) -> np.ndarray:
    """The sensed state's fields in one array (taking them as tuples costs less than building it in Python)."""
    x = np.empty(_STATE)
    for k in range(9):
        x[_ROT + k] = rot[k]
    for k in range(3):
        x[_POS + k], x[_LIN_W + k], x[_ANG_W + k] = pos[k], lin_w[k], ang_w[k]
        x[_LIN_B + k], x[_ANG_B + k] = lin_b[k], ang_b[k]
    for k in range(12):
        x[_FEET + k], x[_Q + k] = feet[k], q[k]
    for leg in range(4):
        for k in range(9):
            x[_JAC + 9 * leg + k] = jac[leg][k]
    return x


@numba.njit(cache=True, nogil=True)
def _smoothstep(s: float) -> tuple[float, float]:
    """Cubic 0 -> 1 on [0, 1] and its derivative."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


@numba.njit(cache=True, nogil=True)
def _wrench(x: np.ndarray, cmd: np.ndarray, mem: np.ndarray, g: np.ndarray, yaw: float, roll: float,
            pitch: float) -> np.ndarray:
    """The base wrench (world force, torque about the centre of mass) the stance feet should produce:
    twist tracking with the command's rate of change as feed-forward and a bounded position and yaw
    integral, PD on height and on a level attitude. Updates the references in ``mem``."""
    r = x[_ROT:_ROT + 9]
    px, py, pz = x[_POS], x[_POS + 1], x[_POS + 2]
    lvx, lvy, lvz = x[_LIN_W], x[_LIN_W + 1], x[_LIN_W + 2]
    wwx, wwy, wwz = x[_ANG_W], x[_ANG_W + 1], x[_ANG_W + 2]
    vx, vy, wz = cmd[0], cmd[1], cmd[2]
    dt = g[_G_DT]
    cy, sy = math.cos(yaw), math.sin(yaw)
    vcx, vcy = cy * vx - sy * vy, sy * vx + cy * vy
    # the commanded twist's rate of change (feed-forward acceleration)
    dvx, dvy = (vx - mem[_PREV_CMD]) / dt, (vy - mem[_PREV_CMD + 1]) / dt
    mem[_PREV_CMD], mem[_PREV_CMD + 1], mem[_PREV_CMD + 2] = vx, vy, wz
    afx = cy * dvx - sy * dvy - wz * vcy
    afy = sy * dvx + cy * dvy + wz * vcx
    # bounded position reference (integral action on the velocity error), bounded per heading
    # axis: a small lateral bound keeps a sideways push from being walked back afterwards
    rx_, ry_ = mem[_POS_REF] + vcx * dt, mem[_POS_REF + 1] + vcy * dt
    ex, ey = rx_ - px, ry_ - py
    elon, elat = cy * ex + sy * ey, -sy * ex + cy * ey
    if abs(elon) > g[_G_MAX_LON] or abs(elat) > g[_G_MAX_LAT]:
        elon = max(-g[_G_MAX_LON], min(g[_G_MAX_LON], elon))
        elat = max(-g[_G_MAX_LAT], min(g[_G_MAX_LAT], elat))
        ex, ey = cy * elon - sy * elat, sy * elon + cy * elat
        rx_, ry_ = px + ex, py + ey
    mem[_POS_REF], mem[_POS_REF + 1] = rx_, ry_
    ax = afx + g[_G_KV_XY] * (vcx - lvx) + g[_G_KP_XY] * ex
    ay = afy + g[_G_KV_XY] * (vcy - lvy) + g[_G_KP_XY] * ey
    az = g[_G_KP_Z] * (g[_G_BODY_HEIGHT] - pz) - g[_G_KD_Z] * lvz
    yaw_ref = mem[_YAW_REF] + wz * dt
    yaw_err = (yaw_ref - yaw + math.pi) % (2.0 * math.pi) - math.pi
    if abs(yaw_err) > g[_G_MAX_YAW_ERROR]:
        yaw_err = math.copysign(g[_G_MAX_YAW_ERROR], yaw_err)
        yaw_ref = yaw + yaw_err
    mem[_YAW_REF] = yaw_ref
    # attitude PD in the heading frame (level trunk, heading yaw_ref), back to the world
    whx, why = cy * wwx + sy * wwy, -sy * wwx + cy * wwy
    al_x = -g[_G_KP_ROLL_PITCH] * roll - g[_G_KD_ROLL_PITCH] * whx
    al_y = -g[_G_KP_ROLL_PITCH] * pitch - g[_G_KD_ROLL_PITCH] * why
    al_z = g[_G_KP_YAW] * yaw_err + g[_G_KD_YAW] * (wz - wwz)
    awx, awy = cy * al_x - sy * al_y, sy * al_x + cy * al_y
    # torque = R I R^T alpha
    bx = r[0] * awx + r[3] * awy + r[6] * al_z
    by = r[1] * awx + r[4] * awy + r[7] * al_z
    bz = r[2] * awx + r[5] * awy + r[8] * al_z
    i = g[_G_INERTIA:_G_INERTIA + 9]
    tx, ty, tz = i[0] * bx + i[1] * by + i[2] * bz, i[3] * bx + i[4] * by + i[5] * bz, i[6] * bx + i[7] * by + i[8] * bz
    w = np.empty(6)
    w[0], w[1], w[2] = g[_G_MASS] * ax, g[_G_MASS] * ay, g[_G_MASS] * (az + GRAVITY)
    w[3] = r[0] * tx + r[1] * ty + r[2] * tz
    w[4] = r[3] * tx + r[4] * ty + r[5] * tz
    w[5] = r[6] * tx + r[7] * ty + r[8] * tz
    return w


@numba.njit(cache=True, nogil=True)
def _stance_torques(x: np.ndarray, legs: np.ndarray, feet_w: np.ndarray, wrench: np.ndarray, g: np.ndarray,
                    out: np.ndarray) -> None:
    """Stance-leg torques ``-Jᵀ Rᵀ f`` of the QP's ground forces (the normal-force bound ramps in after
    touchdown and out before lift-off), into the command's feed-forward and force slots."""
    r = x[_ROT:_ROT + 9]
    n = 0
    for i in range(4):
        n += legs[i] < g[_G_DUTY]
    if n == 0:
        return
    cw = np.empty(3)
    for k in range(3):
        cw[k] = x[_POS + k] + r[3 * k] * g[_G_COM] + r[3 * k + 1] * g[_G_COM + 1] + r[3 * k + 2] * g[_G_COM + 2]
    ramp = g[_G_FORCE_RAMP] * g[_G_DUTY]
    arms = np.empty((n, 3))
    fz_max = np.empty(n)
    which = np.empty(n, dtype=np.int64)
    j = 0
    for i in range(4):
        if legs[i] < g[_G_DUTY]:
            edge = min(legs[i], g[_G_DUTY] - legs[i])
            fz_max[j] = g[_G_FZ_MAX] * max(edge / ramp, 0.05) if edge < ramp else g[_G_FZ_MAX]
            arms[j] = feet_w[i] - cw
            which[j] = i
            j += 1
    forces, _ = stance_forces(arms, wrench, fz_max, np.zeros((n, 3)), g[_G_WEIGHTS:_G_WEIGHTS + 6],
                              g[_G_REGULARISATION], g[_G_FRICTION],
                              g[_G_FZ_MIN])
    for j in range(n):
        i = which[j]
        gx, gy, gz = forces[j, 0], forces[j, 1], forces[j, 2]
        out[60 + 3 * i], out[61 + 3 * i], out[62 + 3 * i] = gx, gy, gz
        # tau = -J^T R^T f: the leg pushes on the ground with -f
        fbx = r[0] * gx + r[3] * gy + r[6] * gz
        fby = r[1] * gx + r[4] * gy + r[7] * gz
        fbz = r[2] * gx + r[5] * gy + r[8] * gz
        jac = x[_JAC + 9 * i:_JAC + 9 * i + 9]
        out[48 + 3 * i] = -(jac[0] * fbx + jac[3] * fby + jac[6] * fbz)
        out[49 + 3 * i] = -(jac[1] * fbx + jac[4] * fby + jac[7] * fbz)
        out[50 + 3 * i] = -(jac[2] * fbx + jac[5] * fby + jac[8] * fbz)


@numba.njit(cache=True, nogil=True)
def _swing(x: np.ndarray, i: int, leg_phase: float, yaw: float, vcx: float, vcy: float, wz: float, lift: float,
           start: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    """Joint angle and rate targets of swing leg ``i``: its toe on a world-frame path from lift-off at
    ``start`` to a Raibert touchdown point, apex ``lift`` above the ground, through analytic IK."""
    r = x[_ROT:_ROT + 9]
    px, py, pz = x[_POS], x[_POS + 1], x[_POS + 2]
    lvx, lvy, lvz = x[_LIN_W], x[_LIN_W + 1], x[_LIN_W + 2]
    wbx, wby, wbz = x[_ANG_B], x[_ANG_B + 1], x[_ANG_B + 2]
    swing_dur = g[_G_PERIOD_S] * (1.0 - g[_G_DUTY])
    ph = (leg_phase - g[_G_DUTY]) / (1.0 - g[_G_DUTY])
    t_left = (1.0 - ph) * swing_dur
    # nominal foot (below the hip) at touchdown, the body moving with the commanded twist
    c2, s2 = math.cos(yaw + wz * t_left), math.sin(yaw + wz * t_left)
    nx, ny = g[_G_NOMINAL + 2 * i], g[_G_NOMINAL + 2 * i + 1]
    ux, uy = c2 * nx - s2 * ny, s2 * nx + c2 * ny
    lim = g[_G_PLACEMENT_LIMIT]
    fbx = max(-lim, min(lim, g[_G_RAIBERT_GAIN] * (lvx - vcx)))
    fby = max(-lim, min(lim, g[_G_RAIBERT_GAIN] * (lvy - vcy)))
    # half a stance of the hip's travel under the commanded twist, plus feedback
    half_stance = 0.5 * g[_G_PERIOD_S] * g[_G_DUTY]
    tgx = px + vcx * t_left + ux + half_stance * (vcx - wz * uy) + fbx
    tgy = py + vcy * t_left + uy + half_stance * (vcy + wz * ux) + fby
    sx, sy, sz = start[0], start[1], start[2]
    # horizontal progress completes a little before touchdown
    hs, dhs = _smoothstep(ph / 0.85)
    rate = 1.0 / (0.85 * swing_dur)
    gx, gy = sx + (tgx - sx) * hs, sy + (tgy - sy) * hs
    gvx, gvy = (tgx - sx) * dhs * rate, (tgy - sy) * dhs * rate
    apex = TOE_RADIUS + lift
    if ph < 0.5:
        zs, dzs = _smoothstep(2.0 * ph)
        gz = sz + (apex - sz) * zs
        gvz = (apex - sz) * dzs * 2.0 / swing_dur
    else:
        end = TOE_RADIUS - g[_G_TOUCHDOWN_DEPTH]
        zs, dzs = _smoothstep(2.0 * ph - 1.0)
        gz = apex + (end - apex) * zs
        gvz = (end - apex) * dzs * 2.0 / swing_dur
    # target and its velocity relative to the moving base, in the base frame
    dx, dy, dz = gx - px, gy - py, gz - pz
    bx = r[0] * dx + r[3] * dy + r[6] * dz
    by = r[1] * dx + r[4] * dy + r[7] * dz
    bz = r[2] * dx + r[5] * dy + r[8] * dz
    ex, ey, ez = gvx - lvx, gvy - lvy, gvz - lvz
    tvx = r[0] * ex + r[3] * ey + r[6] * ez - (wby * bz - wbz * by)
    tvy = r[1] * ex + r[4] * ey + r[7] * ez - (wbz * bx - wbx * bz)
    tvz = r[2] * ex + r[5] * ey + r[8] * ez - (wbx * by - wby * bx)
    q = leg_ik(i, bx, by, bz)
    dq = solve3(x[_JAC + 9 * i:_JAC + 9 * i + 9], tvx, tvy, tvz)
    for j in range(3):
        k = 3 * i + j
        out[k] = min(JOINT_UPPER[k], max(JOINT_LOWER[k], q[j]))
        out[12 + k] = dq[j]
        out[24 + k] = g[_G_SWING_KP + j]
        out[36 + k] = g[_G_SWING_KD + j]


@numba.njit(cache=True, nogil=True)
def _tick(state: tuple, vx: float, vy: float, wz: float, lift: float, mem: np.ndarray, g: np.ndarray) -> np.ndarray:
    """One control tick of the expert (see :meth:`TrotExpert.act`) from the sensed state's fields; updates
    ``mem``, returns the command."""
    x = _pack(*state)
    out = np.zeros(_OUT)
    cmd = np.array((vx, vy, wz))
    r = x[_ROT:_ROT + 9]
    roll, pitch, yaw = math.atan2(r[7], r[8]), math.asin(max(-1.0, min(1.0, -r[6]))), math.atan2(r[3], r[0])
    cy, sy = math.cos(yaw), math.sin(yaw)
    vcx, vcy = cy * cmd[0] - sy * cmd[1], sy * cmd[0] + cy * cmd[1]
    wrench = _wrench(x, cmd, mem, g, yaw, roll, pitch)
    legs = np.empty(4)
    feet_w = np.empty((4, 3))
    for i in range(4):
        legs[i] = (mem[_PHASE] + TROT_OFFSETS[i]) % 1.0
        f = x[_FEET + 3 * i:_FEET + 3 * i + 3]
        for k in range(3):
            feet_w[i, k] = x[_POS + k] + r[3 * k] * f[0] + r[3 * k + 1] * f[1] + r[3 * k + 2] * f[2]
    _stance_torques(x, legs, feet_w, wrench, g, out)
    out[:12] = x[_Q:_Q + 12]
    wbx, wby, wbz = x[_ANG_B], x[_ANG_B + 1], x[_ANG_B + 2]
    vbx, vby, vbz = x[_LIN_B], x[_LIN_B + 1], x[_LIN_B + 2]
    for i in range(4):
        if legs[i] < g[_G_DUTY]:
            # damp joint motion about the rate that keeps the foot still on the ground
            fx, fy, fz = x[_FEET + 3 * i], x[_FEET + 3 * i + 1], x[_FEET + 3 * i + 2]
            dq = solve3(x[_JAC + 9 * i:_JAC + 9 * i + 9], -(vbx + wby * fz - wbz * fy), -(vby + wbz * fx - wbx * fz),
                        -(vbz + wbx * fy - wby * fx))
            for j in range(3):
                out[12 + 3 * i + j] = dq[j]
                out[36 + 3 * i + j] = g[_G_STANCE_KD + j]
            mem[_WAS_STANCE + i] = 1.0
            continue
        start = mem[_SWING_START + 3 * i:_SWING_START + 3 * i + 3]
        if mem[_WAS_STANCE + i] > 0.5:
            start[:] = feet_w[i]
            mem[_WAS_STANCE + i] = 0.0
        _swing(x, i, legs[i], yaw, vcx, vcy, cmd[2], lift, start, g, out)
    mem[_PHASE] = (mem[_PHASE] + g[_G_DT] / g[_G_PERIOD_S]) % 1.0
    return out


class TrotExpert:
    """Clock-driven trot controller; one instance per robot and episode."""

    def __init__(self, config: TrotExpertConfig | None = None, rate_hz: int = 400):
        self.config = config or TrotExpertConfig()
        self.dt = 1.0 / rate_hz
        self._gains = _gains(self.config, self.dt)
        self._mem = np.zeros(_MEMORY)
        self._mem[_WAS_STANCE:_WAS_STANCE + 4] = 1.0
        self._started = False
        #: Ground forces (world, leg-major x, y, z) the stance QP asked for at the last tick.
        self.last_forces = [0.0] * 12

    @property
    def phase(self) -> float:
        """The gait clock in [0, 1): this tick's phase until :meth:`act` advances it."""
        return float(self._mem[_PHASE])

    def leg_phases(self, phase: float | None = None) -> list[float]:
        """Each leg's phase in [0, 1): stance for ``[0, duty)``, swing after."""
        ph = self.phase if phase is None else phase
        return [(ph + o) % 1.0 for o in TROT_OFFSETS]

    def reset(self, state: TickState) -> None:
        """Start a new episode from ``state``: phase 0, references at the current pose."""
        mem = self._mem
        mem[:] = 0.0
        mem[_POS_REF], mem[_POS_REF + 1] = state.pos[0], state.pos[1]
        mem[_YAW_REF] = state.rpy()[2]
        mem[_WAS_STANCE:_WAS_STANCE + 4] = 1.0
        self._started = True

    def act(self, s: TickState, cmd: Sequence[float] | np.ndarray,
            swing_height: float | None = None) -> JointCommand:
        """The servo command for this tick from the sensed state ``s`` and the commanded twist
        ``cmd`` = (v_x, v_y, w_z) in the heading frame; ``swing_height`` (m) overrides the
        configured swing apex height.

        :attr:`phase` read before ``act`` is this tick's gait phase; ``act`` advances the clock.
        """
        if not self._started:
            self.reset(s)
        lift = self.config.swing_height if swing_height is None else float(swing_height)
        state = (s.rot, s.pos, s.lin_w, s.ang_w, s.lin_b, s.ang_b, tuple(s.feet), tuple(s.jac), tuple(s.q))
        out = _tick(state, float(cmd[0]), float(cmd[1]), float(cmd[2]), lift, self._mem, self._gains).tolist()
        self.last_forces = out[60:72]
        return JointCommand(q_des=out[0:12], dq_des=out[12:24], kp=out[24:36], kd=out[36:48], tau_ff=out[48:60])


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
