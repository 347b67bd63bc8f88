"""Unitree A1 in pybullet: flat ground, torque-controlled joints, layout state reads, pushes, falls.

Frames. pybullet reports the base pose at the trunk's centre of mass in its principal-inertia
axes, which sit about 13 mm and 0.75 degrees away from the URDF trunk frame. The *base frame* used
everywhere here has its origin at the trunk centre of mass (what ``base_pos`` logs) and the axes of
the URDF trunk link (x forward, y left, z up), so a level trunk reads gravity ``(0, 0, -1)`` and
``foot_pos`` satisfies ``toe_world = base_pos + R(base_quat) @ foot_pos`` exactly.

Contacts. ``contact_force`` is the whole force the ground exerts on each toe (world frame): the
normal force along the contact normal plus both friction components, summed over the toe's contact
points. A foot is in contact while that force's vertical part exceeds ``contact_threshold_n``.

Each :class:`QuadrupedSim` owns its own pybullet DIRECT client, so several run in one process.
A control tick of ``1 / rate_hz`` seconds is ``substeps`` physics steps; the joint servo (PD plus
feed-forward torque, clipped to the URDF limits) is evaluated at every physics step. The per-tick
paths use plain floats and batched pybullet calls because they run hundreds of thousands of times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet_data

from ..errors import OscError
from ..layout.quadruped import QUADRUPED
from ..rotation import quat_rows, rpy_of_rows
from ._quiet import import_pybullet
from .a1_model import (
    CALF_LINKS,
    MOTOR_JOINTS,
    STAND_JOINTS,
    TOE_LINKS,
    TOE_RADIUS,
    TORQUE_LIMITS,
    TRUNK_COM_URDF,
    leg_fk,
    leg_forward_kinematics,
)

pb = import_pybullet()

_TOE_INDEX = {link: i for i, link in enumerate(TOE_LINKS)}
_ALLOWED_GROUND_LINKS = frozenset(TOE_LINKS + CALF_LINKS)
_N_JOINTS = len(MOTOR_JOINTS)
_LOWEST_LIMIT = min(TORQUE_LIMITS)


@dataclass(frozen=True)
class QuadrupedSimConfig:
    """Physics and sensing settings of the A1 simulation."""

    rate_hz: int = QUADRUPED.rate_hz
    substeps: int = 5
    solver_iterations: int = 50
    gravity: float = 9.81
    #: Toe friction coefficient; bullet multiplies it with the plane's (1.0).
    foot_friction: float = 0.8
    #: A foot is in contact when the ground pushes on it with more than this normal force (N).
    contact_threshold_n: float = 1.0
    #: Fall when the base centre of mass is lower than this (m) ...
    fall_min_height: float = 0.12
    #: ... or roll or pitch exceed this (rad).
    fall_max_tilt: float = 0.9

    def __post_init__(self) -> None:
        if self.rate_hz <= 0 or self.substeps <= 0:
            raise OscError(f"rate_hz and substeps must be positive, got {self.rate_hz} and {self.substeps}")
        if self.solver_iterations <= 0:
            raise OscError(f"solver_iterations must be positive, got {self.solver_iterations}")

    @property
    def physics_dt(self) -> float:
        """Physics step in seconds (the control period divided by ``substeps``)."""
        return 1.0 / (self.rate_hz * self.substeps)


@dataclass
class JointCommand:
    """Per-joint servo command held for one control tick (12 floats each, joint order).

    The torque at every physics step is ``kp (q_des - q) + kd (dq_des - dq) + tau_ff``,
    clipped to the URDF limits.
    """

    q_des: list[float]
    dq_des: list[float]
    kp: list[float]
    kd: list[float]
    tau_ff: list[float]


class TickState:
    """Everything sensed at one control tick, as plain floats.

    ``rot`` is the trunk rotation (base -> world) row-major; ``feet`` and ``forces`` are flat
    (leg-major x, y, z); ``jac`` holds each leg's row-major toe Jacobian in the base frame.
    """

    __slots__ = (
        "q", "dq", "pos", "quat", "rot", "lin_w", "ang_w", "lin_b", "ang_b",
        "feet", "jac", "forces", "contact", "body_contact", "push",
    )  # fmt: skip

    def __init__(
        self,
        q: list[float],
        dq: list[float],
        pos: tuple[float, float, float],
        quat: tuple[float, float, float, float],
        rot: tuple[float, ...],
        lin_w: tuple[float, float, float],
        ang_w: tuple[float, float, float],
        lin_b: tuple[float, float, float],
        ang_b: tuple[float, float, float],
        feet: list[float],
        jac: list[tuple[float, ...]],
        forces: list[float],
        contact: list[bool],
        body_contact: bool,
        push: tuple[float, float, float],
    ):
        self.q, self.dq, self.pos, self.quat, self.rot = q, dq, pos, quat, rot
        self.lin_w, self.ang_w, self.lin_b, self.ang_b = lin_w, ang_w, lin_b, ang_b
        self.feet, self.jac, self.forces, self.contact = feet, jac, forces, contact
        self.body_contact, self.push = body_contact, push

    @property
    def gravity(self) -> tuple[float, float, float]:
        """Unit gravity direction in the base frame (the world's -z seen from the trunk)."""
        r = self.rot
        return -r[6], -r[7], -r[8]

    def rpy(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw of the trunk (ZYX)."""
        return rpy_of_rows(self.rot)

    def layout_dict(self) -> dict[str, np.ndarray]:
        """The state as QUADRUPED layout fields (all but ``joint_torque``, ``cmd_twist`` and
        ``gait_phase``, which the servo and the controller own)."""
        return {
            "joint_pos": np.array(self.q),
            "joint_vel": np.array(self.dq),
            "foot_pos": np.array(self.feet).reshape(4, 3),
            "contact_force": np.array(self.forces).reshape(4, 3),
            "gravity": np.array(self.gravity),
            "base_lin_vel": np.array(self.lin_b),
            "base_ang_vel": np.array(self.ang_b),
            "base_pos": np.array(self.pos),
            "base_quat": np.array(self.quat),
            "contact": np.array(self.contact, dtype=bool),
            "push_force": np.array(self.push),
        }


class QuadrupedSim:
    """One A1 on flat ground in its own pybullet DIRECT client.

    Typical loop: ``s = sim.sense()``, compute a :class:`JointCommand`, ``sim.step(cmd)``.
    """

    def __init__(self, config: QuadrupedSimConfig | None = None):
        self.config = config or QuadrupedSimConfig()
        cfg = self.config
        cid = pb.connect(pb.DIRECT)
        if cid < 0:
            raise OscError("pybullet could not open a DIRECT physics client")
        self.client = cid
        self.closed = False
        pb.setPhysicsEngineParameter(
            fixedTimeStep=cfg.physics_dt,
            numSubSteps=0,
            numSolverIterations=cfg.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        pb.setGravity(0.0, 0.0, -cfg.gravity, physicsClientId=cid)
        data = pybullet_data.getDataPath()
        self.plane = pb.loadURDF(f"{data}/plane.urdf", physicsClientId=cid)
        self.robot = pb.loadURDF(
            f"{data}/a1/a1.urdf", [0.0, 0.0, 0.4], flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid
        )
        for link in TOE_LINKS:
            pb.changeDynamics(self.robot, link, lateralFriction=cfg.foot_friction, physicsClientId=cid)
        # the default velocity motors would otherwise fight every commanded torque
        pb.setJointMotorControlArray(
            self.robot, MOTOR_JOINTS, pb.VELOCITY_CONTROL, forces=[0.0] * _N_JOINTS, physicsClientId=cid
        )
        info = pb.getDynamicsInfo(self.robot, -1, physicsClientId=cid)
        # pybullet base pose = URDF trunk pose * (CoM offset, principal-inertia orientation)
        self._com_local = (tuple(info[3]), tuple(info[4]))
        ix, iy, iz, iw = info[4]
        self._inv_inertial = (-ix, -iy, -iz, iw)
        self._push_force = (0.0, 0.0, 0.0)
        self._push_steps_left = 0
        self._joint_states: tuple | None = None
        #: When a list, :meth:`step` appends the torques of every physics step to it (for replay).
        self.torque_log: list[list[float]] | None = None
        self.ticks = 0
        self.reset()

    # lifecycle -------------------------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if not self.closed:
            self.closed = True
            pb.disconnect(physicsClientId=self.client)

    def __enter__(self) -> QuadrupedSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def reset(
        self,
        joint_pos: tuple[float, ...] | list[float] = STAND_JOINTS,
        base_xy: tuple[float, float] = (0.0, 0.0),
        base_yaw: float = 0.0,
        base_height: float | None = None,
        base_quat: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Place the robot at rest: joints at ``joint_pos``, trunk level with heading ``base_yaw``.

        ``base_height`` is the base (trunk CoM) height; by default the one that puts the lowest toe
        on the ground. ``base_quat`` (xyzw, trunk frame) overrides the level orientation.
        """
        cid, robot = self.client, self.robot
        if len(joint_pos) != _N_JOINTS:
            raise OscError(f"reset needs {_N_JOINTS} joint positions, got {len(joint_pos)}")
        if base_quat is None:
            base_quat = (0.0, 0.0, math.sin(base_yaw / 2), math.cos(base_yaw / 2))
        rot = np.array(quat_rows(*base_quat)).reshape(3, 3)
        if base_height is None:
            feet, _ = leg_forward_kinematics(np.asarray(joint_pos, dtype=float))
            base_height = TOE_RADIUS - float((feet @ rot.T)[:, 2].min())
        # base_pos is the CoM: step back to the URDF origin, then let pybullet add its inertial frame
        origin = np.array([base_xy[0], base_xy[1], base_height]) - rot @ np.array(TRUNK_COM_URDF)
        pos, orn = pb.multiplyTransforms(origin.tolist(), base_quat, *self._com_local)
        pb.resetBasePositionAndOrientation(robot, pos, orn, physicsClientId=cid)
        pb.resetBaseVelocity(robot, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)
        for j, qj in zip(MOTOR_JOINTS, joint_pos, strict=True):
            pb.resetJointState(robot, j, float(qj), 0.0, physicsClientId=cid)
        # refresh contact points so none from before the reset linger until the next step
        pb.performCollisionDetection(physicsClientId=cid)
        self._push_force = (0.0, 0.0, 0.0)
        self._push_steps_left = 0
        self._joint_states = None
        self.ticks = 0

    # pushes ----------------------------------------------------------------------------------

    def push(self, force: tuple[float, float, float] | list[float], duration_s: float) -> None:
        """Apply ``force`` (N, world frame) at the base centre of mass for ``duration_s`` seconds.

        The force is re-applied at every physics step (pybullet clears external forces after each
        step), starting with the next :meth:`step`; a new push replaces one in progress.
        """
        if len(force) != 3:
            raise OscError(f"push force needs 3 components, got {len(force)}")
        if not duration_s >= 0:
            raise OscError(f"push duration must be >= 0 s, got {duration_s}")
        steps = round(duration_s / self.config.physics_dt)
        self._push_force = (float(force[0]), float(force[1]), float(force[2])) if steps else (0.0, 0.0, 0.0)
        self._push_steps_left = steps

    @property
    def push_force(self) -> tuple[float, float, float]:
        """The external force (N, world) the next physics step applies."""
        return self._push_force if self._push_steps_left else (0.0, 0.0, 0.0)

    # stepping --------------------------------------------------------------------------------

    def _states(self) -> tuple:
        states = self._joint_states
        if states is None:
            states = pb.getJointStates(self.robot, MOTOR_JOINTS, physicsClientId=self.client)
            self._joint_states = states
        return states

    def step(self, cmd: JointCommand) -> tuple[list[float], bool]:
        """Advance one control tick under the joint servo ``cmd``.

        Returns the torque applied over the tick (mean of the clipped per-step torques, joint order)
        and whether any joint hit its torque limit at any physics step.
        """
        cid, robot = self.client, self.robot
        kp, kd = cmd.kp, cmd.kd
        # tau = kp q_des + kd dq_des + ff - kp q - kd dq: fold the constant part once per tick
        # (the per-step loops run 2,000 times a simulated second: plain zips, no strict checks)
        const = [p * a + d * b + f for p, a, d, b, f in zip(kp, cmd.q_des, kd, cmd.dq_des, cmd.tau_ff)]  # noqa: B905
        lowest = _LOWEST_LIMIT
        n = self.config.substeps
        taus = []
        clipped = False
        mode = pb.TORQUE_CONTROL
        joints = MOTOR_JOINTS
        states = self._states()
        for sub in range(n):
            if sub:
                states = pb.getJointStates(robot, joints, physicsClientId=cid)
            tau = [c - p * s[0] - d * s[1] for c, p, d, s in zip(const, kp, kd, states)]  # noqa: B905
            # cheap test against the smallest limit first; the exact one only when it fails
            if (max(tau) > lowest or min(tau) < -lowest) and any(
                t > lim or t < -lim for t, lim in zip(tau, TORQUE_LIMITS)  # noqa: B905
            ):
                clipped = True
                tau = [min(lim, max(-lim, t)) for t, lim in zip(tau, TORQUE_LIMITS)]  # noqa: B905
            taus.append(tau)
            pb.setJointMotorControlArray(robot, joints, mode, forces=tau, physicsClientId=cid)
            if self._push_steps_left:
                pos, _ = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
                pb.applyExternalForce(robot, -1, self._push_force, pos, pb.WORLD_FRAME, physicsClientId=cid)
                self._push_steps_left -= 1
            pb.stepSimulation(physicsClientId=cid)
        self._joint_states = None
        self.ticks += 1
        if self.torque_log is not None:
            self.torque_log.extend(taus)
        inv_n = 1.0 / n
        return [sum(col) * inv_n for col in zip(*taus)], clipped  # noqa: B905

    # sensing ---------------------------------------------------------------------------------

    def sense(self) -> TickState:
        """Read the current state (one batched joint read, base pose and twist, contacts)."""
        cid, robot = self.client, self.robot
        states = self._states()
        pos, orn = pb.getBasePositionAndOrientation(robot, physicsClientId=cid)
        lin, ang = pb.getBaseVelocity(robot, physicsClientId=cid)
        # trunk orientation = pybullet's inertial-frame orientation * inverse(local inertial orientation)
        ax, ay, az, aw = orn
        bx, by, bz, bw = self._inv_inertial
        quat = (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        )
        r = quat_rows(*quat)
        lx, ly, lz = lin
        wx, wy, wz = ang
        # world -> base is R^T
        lin_b = (
            r[0] * lx + r[3] * ly + r[6] * lz,
            r[1] * lx + r[4] * ly + r[7] * lz,
            r[2] * lx + r[5] * ly + r[8] * lz,
        )
        ang_b = (
            r[0] * wx + r[3] * wy + r[6] * wz,
            r[1] * wx + r[4] * wy + r[7] * wz,
            r[2] * wx + r[5] * wy + r[8] * wz,
        )
        q = [s[0] for s in states]
        feet: list[float] = []
        jac = []
        for leg in range(4):
            p, j = leg_fk(leg, q[3 * leg], q[3 * leg + 1], q[3 * leg + 2])
            feet += p
            jac.append(j)
        forces = [0.0] * 12
        body = False
        for c in pb.getContactPoints(robot, self.plane, physicsClientId=cid):
            leg = _TOE_INDEX.get(c[3])
            if leg is None:
                if c[3] not in _ALLOWED_GROUND_LINKS:
                    body = True
                continue
            fn, f1, f2 = c[9], c[10], c[12]
            nrm, d1, d2 = c[7], c[11], c[13]
            k = 3 * leg
            # pybullet reports the friction directions as acting on the plane (body B)
            forces[k] += fn * nrm[0] - f1 * d1[0] - f2 * d2[0]
            forces[k + 1] += fn * nrm[1] - f1 * d1[1] - f2 * d2[1]
            forces[k + 2] += fn * nrm[2] - f1 * d1[2] - f2 * d2[2]
        thr = self.config.contact_threshold_n
        contact = [forces[2] > thr, forces[5] > thr, forces[8] > thr, forces[11] > thr]
        dq = [s[1] for s in states]
        return TickState(q, dq, pos, quat, r, lin, ang, lin_b, ang_b, feet, jac, forces, contact, body, self.push_force)

    def observe(self) -> dict[str, np.ndarray]:
        """The current state as a dict of QUADRUPED layout fields (see :meth:`TickState.layout_dict`)."""
        return self.sense().layout_dict()

    def fall_reason(self, state: TickState | None = None) -> str | None:
        """Why the robot counts as fallen (a body link other than toe or calf touching the ground,
        base too low, roll or pitch too large), or ``None`` while it is up."""
        s = self.sense() if state is None else state
        cfg = self.config
        if s.body_contact:
            return "body link in contact with the ground"
        if s.pos[2] < cfg.fall_min_height:
            return f"base height {s.pos[2]:.3f} m below {cfg.fall_min_height} m"
        roll, pitch, _ = s.rpy()
        if abs(roll) > cfg.fall_max_tilt or abs(pitch) > cfg.fall_max_tilt:
            return f"tilt (roll {roll:.2f}, pitch {pitch:.2f} rad) beyond {cfg.fall_max_tilt} rad"
        return None

    def toe_positions_world(self) -> np.ndarray:
        """Toe centres in the world from pybullet's own forward kinematics (4, 3), for checks."""
        states = pb.getLinkStates(self.robot, TOE_LINKS, computeForwardKinematics=True, physicsClientId=self.client)
        return np.array([s[4] for s in states])
