"""robosuite Franka Panda reaching environment: a table, a visual goal marker, OSC position control at 20 Hz.

Positions are in the robot base frame (the ``robot0_base`` body). The arm runs robosuite's
``OSC_POSITION`` part controller with delta inputs applied to the *desired* set-point (goal update
mode ``"desired"``), so an action is the normalised change of the end-effector set-point and the
controller holds a fixed orientation goal: gripper pointing straight down. MuJoCo state is read
directly (robosuite observables are switched off), and arm–table contacts are counted at every
physics step. :class:`JointReachEnv` is the same scene under robosuite's ``JOINT_POSITION``
controller with absolute joint targets, for deploying joint-space planners.
"""

from __future__ import annotations

from collections import OrderedDict

import mujoco
import numpy as np

from ..errors import OscError
from ..layout.arm import ARM
from .arm_config import ARM_CONTROLLER, PANDA_VELOCITY_LIMITS, JointReachConfig, ReachConfig
from .arm_ik import (
    ARM_JOINTS,
    BASE_BODY,
    GRIP_SITE,
    GRIPPER_DOWN,
    HOME_QPOS,
    PandaKinematics,
    import_robosuite_quietly,
)

import_robosuite_quietly()

from robosuite.environments.manipulation.manipulation_env import ManipulationEnv  # noqa: E402
from robosuite.models.arenas import TableArena  # noqa: E402
from robosuite.models.tasks import ManipulationTask  # noqa: E402
from robosuite.utils.mjcf_utils import new_body, new_site  # noqa: E402

GOAL_SITE = "reach_goal"
GOAL_BODY = "reach_goal_marker"
TABLE_GEOM = "table_collision"


def _quat_xyzw(rot: np.ndarray) -> np.ndarray:
    wxyz = np.empty(4)
    mujoco.mju_mat2Quat(wxyz, np.ascontiguousarray(rot).ravel())
    return np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])


#: Quaternion (xyzw) of :data:`GRIPPER_DOWN`; ``ee_quat`` is kept in its hemisphere so it never flips sign.
DOWN_QUAT_XYZW = _quat_xyzw(GRIPPER_DOWN)


class _ReachTask(ManipulationEnv):
    """robosuite task: Panda on a table with a non-colliding goal site; no observables, no reward."""

    def __init__(self, config: ReachConfig, **kwargs: object):
        self.reach_config = config
        self.table_offset = np.array((0.0, 0.0, config.table_height))
        self.goal_world = np.zeros(3)
        self.contact_count = 0
        super().__init__(**kwargs)

    def _load_model(self) -> None:
        super()._load_model()
        robot_model = self.robots[0].robot_model
        robot_model.set_base_xpos(robot_model.base_xpos_offset["table"](self.reach_config.table_size[0]))
        arena = TableArena(table_full_size=self.reach_config.table_size, table_offset=self.table_offset)
        arena.set_origin([0, 0, 0])
        # a site never collides; it rides on a mocap body so that moving it is a data (not model) change
        marker = new_body(GOAL_BODY, mocap="true")
        marker.append(new_site(GOAL_SITE, rgba=(0.1, 0.9, 0.1, 0.6), size=(0.015,), group=1))
        arena.worldbody.append(marker)
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[r.robot_model for r in self.robots])

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model._model
        if getattr(self, "_refs_model", None) is m:  # robosuite calls this on every reset; the model is fixed
            return
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(b)) or "" for b in m.geom_bodyid]
        self.robot_geom_mask = np.array([n.startswith(("robot0_", "gripper0_")) for n in names])
        self.table_geom_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, TABLE_GEOM)
        self.goal_mocap_id = int(m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, GOAL_BODY)])
        self._refs_model = m

    def _setup_observables(self) -> OrderedDict:
        return OrderedDict()

    def _reset_internal(self) -> None:
        super()._reset_internal()
        self.sim.data._data.mocap_pos[self.goal_mocap_id] = self.goal_world
        self.contact_count = 0

    def _pre_action(self, action: np.ndarray, policy_step: bool = False) -> None:
        super()._pre_action(action, policy_step)
        # step1 has just run collision detection for this physics step
        d = self.sim.data._data
        if d.ncon:
            g1 = d.contact.geom1
            g2 = d.contact.geom2
            tid = self.table_geom_id
            mask = self.robot_geom_mask
            self.contact_count += int(np.count_nonzero(((g1 == tid) & mask[g2]) | ((g2 == tid) & mask[g1])))

    def reward(self, action: np.ndarray | None = None) -> float:
        return 0.0

    def _check_success(self) -> bool:
        return False


class ReachEnv:
    """Panda reaching a goal on the table, controlled at 20 Hz through OSC position deltas.

    ``reset`` draws the start configuration and goal from a generator (or takes them explicitly
    with ``reset_to``); ``step`` applies one normalised 3-D set-point delta; the state of the
    current tick is read with :meth:`state` or :meth:`read_into`. Resetting is deterministic:
    the same start and goal give bit-identical episodes whatever ran before.
    """

    layout = ARM
    _task_class: type[_ReachTask] = _ReachTask

    def __init__(self, config: ReachConfig | None = None):
        self.config = config or ReachConfig()
        self._task = self._task_class(
            self.config,
            robots="Panda",
            controller_configs=self.config.controller_config(),
            initialization_noise=None,
            use_camera_obs=False,
            has_renderer=False,
            has_offscreen_renderer=False,
            control_freq=ARM.rate_hz,
            horizon=10**9,
            ignore_done=True,
            hard_reset=False,
        )
        self.robot = self._task.robots[0]
        sim = self._task.sim
        self.model: mujoco.MjModel = sim.model._model
        self.data: mujoco.MjData = sim.data._data
        m = self.model
        self._site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, GRIP_SITE)
        self._base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ARM_JOINTS]
        self._qadr = m.jnt_qposadr[joints].copy()
        self._vadr = m.jnt_dofadr[joints].copy()
        self.lower = m.jnt_range[joints, 0].copy()
        self.upper = m.jnt_range[joints, 1].copy()
        self.base_pos = self.data.xpos[self._base].copy()
        self.base_rot = self.data.xmat[self._base].reshape(3, 3).copy()
        center = self.data.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "robot0_right_center")]
        center_rot = self.data.site_xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "robot0_right_center")]
        if not (np.allclose(center, self.base_pos) and np.allclose(center_rot.reshape(3, 3), self.base_rot)):
            raise OscError("robosuite's arm controller frame differs from the robot base frame")
        #: Table surface height in the base frame (m).
        self.table_z = float(self.config.table_height - self.base_pos[2])
        self._action = np.zeros(self._task.action_dim)
        self._vel6 = np.zeros(6)
        self._goal = np.zeros(3)
        self.tick = 0

    # -- episode control ---------------------------------------------------------------------

    def sample_goal(self, rng: np.random.Generator) -> np.ndarray:
        """A goal drawn uniformly from the configured region, at the goal height above the table (base frame)."""
        c = self.config
        return np.array([rng.uniform(*c.goal_x), rng.uniform(*c.goal_y), self.table_z + c.goal_height])

    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        """Home configuration plus uniform per-joint noise, clipped to the joint limits."""
        noise = rng.uniform(-self.config.init_noise, self.config.init_noise, size=7)
        return np.clip(HOME_QPOS + noise, self.lower, self.upper)

    def reset(self, rng: np.random.Generator | np.random.SeedSequence | int) -> None:
        """Start an episode: draw the start configuration, then the goal, from ``rng`` (or a seed)."""
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        q0 = self.sample_start(gen)
        goal = self.sample_goal(gen)
        self.reset_to(q0, goal)

    def reset_to(self, q0: np.ndarray, goal_pos: np.ndarray) -> None:
        """Start an episode at joint angles ``q0`` with the goal at ``goal_pos`` (base frame)."""
        q0 = np.asarray(q0, dtype=np.float64)
        goal = np.asarray(goal_pos, dtype=np.float64)
        if q0.shape != (7,) or goal.shape != (3,) or not (np.isfinite(q0).all() and np.isfinite(goal).all()):
            raise OscError("reset_to wants 7 finite joint angles and a finite 3-D goal")
        self._goal = goal.copy()
        self._task.goal_world = self.base_pos + self.base_rot @ goal
        self.robot.init_qpos = q0.copy()
        self._task.reset()
        self._anchor_controller()
        self._sync()
        self.tick = 0

    def _anchor_controller(self) -> None:
        """Set the freshly reset arm controller's goal to the start state."""
        ctrl = self.robot.composite_controller.get_controller(ARM_CONTROLLER)
        # robosuite resets the goal in world coordinates although inputs are in the base frame;
        # re-anchor it, and hold a fixed down-pointing orientation by updating the desired goal
        ctrl.set_goal_update_mode("desired")
        ctrl.goal_pos = self.ee_pos
        ctrl.goal_ori = GRIPPER_DOWN.copy()

    def step(self, action: np.ndarray) -> None:
        """Apply one control tick: the normalised set-point delta ``action`` (3,), clipped to [-1, 1]."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise OscError(f"reach action must be 3 finite numbers, got {action!r}")
        self._action[:3] = a
        self._task.step(self._action)
        self._sync()
        self.tick += 1

    def _sync(self) -> None:
        # lite-physics stepping leaves positions and velocities of derived frames one physics step
        # behind qpos; recompute them so ee_pos is the forward kinematics of joint_pos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_comVel(self.model, self.data)

    def close(self) -> None:
        """Release the simulation."""
        self._task.close()

    # -- state ---------------------------------------------------------------------------------

    @property
    def goal_pos(self) -> np.ndarray:
        """Goal position (base frame, m)."""
        return self._goal.copy()

    @property
    def joint_pos(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    @property
    def joint_vel(self) -> np.ndarray:
        return self.data.qvel[self._vadr].copy()

    @property
    def ee_pos(self) -> np.ndarray:
        """Grip-site position (base frame, m)."""
        return self.base_rot.T @ (self.data.site_xpos[self._site] - self.base_pos)

    @property
    def ee_rot(self) -> np.ndarray:
        """Grip-site rotation matrix in the base frame."""
        return self.base_rot.T @ self.data.site_xmat[self._site].reshape(3, 3)

    @property
    def ee_quat(self) -> np.ndarray:
        """Grip-site orientation, quaternion xyzw in the base frame, in the hemisphere of the down pose."""
        q = _quat_xyzw(self.ee_rot)
        return -q if q @ DOWN_QUAT_XYZW < 0 else q

    @property
    def ee_vel(self) -> np.ndarray:
        """Grip-site linear velocity (base frame, m/s)."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._site, self._vel6, 0)
        return self.base_rot.T @ self._vel6[3:]

    @property
    def setpoint(self) -> np.ndarray:
        """The OSC controller's current position set-point (base frame, m)."""
        return np.array(self.robot.composite_controller.get_controller(ARM_CONTROLLER).goal_pos)

    @property
    def goal_error(self) -> float:
        """Distance from the grip site to the goal (m)."""
        return float(np.linalg.norm(self.ee_pos - self._goal))

    @property
    def table_contacts(self) -> int:
        """Arm–table contacts counted over every physics step since the last reset."""
        return self._task.contact_count

    def is_success(self, ee_pos: np.ndarray, ee_vel: np.ndarray) -> bool:
        """Within ``success_radius`` of the goal and slower than ``success_speed``."""
        return bool(
            np.linalg.norm(ee_pos - self._goal) < self.config.success_radius
            and np.linalg.norm(ee_vel) < self.config.success_speed
        )

    def state(self) -> dict[str, np.ndarray]:
        """The current tick as the ARM layout's fields (float64 here; episodes store float32)."""
        ee = self.ee_pos
        vel = self.ee_vel
        return {
            "joint_pos": self.joint_pos,
            "joint_vel": self.joint_vel,
            "ee_pos": ee,
            "ee_quat": self.ee_quat,
            "goal_pos": self.goal_pos,
            "success": np.array([self.is_success(ee, vel)]),
        }

    def read_into(self, buffers: dict[str, np.ndarray], k: int) -> np.ndarray:
        """Write the current tick's state fields into row ``k`` of preallocated arrays; returns the ee velocity.

        ``buffers`` holds arrays of the layout's state fields (all but ``action``), shape ``(n, *field.shape)``.
        """
        ee = self.ee_pos
        vel = self.ee_vel
        buffers["joint_pos"][k] = self.data.qpos[self._qadr]
        buffers["joint_vel"][k] = self.data.qvel[self._vadr]
        buffers["ee_pos"][k] = ee
        buffers["ee_quat"][k] = self.ee_quat
        buffers["goal_pos"][k] = self._goal
        buffers["success"][k] = self.is_success(ee, vel)
        return vel


# -- joint-position control (deployment) ---------------------------------------------------------

class _LinearRamp:
    """First-order hold of joint targets across the physics substeps of one control tick.

    robosuite 1.5's ``LinearInterpolator`` divides the remaining distance by the remaining steps but
    restarts from the segment start every substep, so its ramp is not linear; this one is.
    """

    order = 1

    def __init__(self, start: np.ndarray, substeps: int) -> None:
        self.start = np.array(start, dtype=np.float64)
        self.goal = self.start.copy()
        self.substeps = int(substeps)
        self.step = 0

    def set_goal(self, goal: np.ndarray) -> None:
        self.start, self.goal = self.goal, np.array(goal, dtype=np.float64)
        self.step = 0

    def get_interpolated_goal(self) -> np.ndarray:
        self.step = min(self.step + 1, self.substeps)
        return self.start + (self.goal - self.start) * (self.step / self.substeps)


class _JointReachTask(_ReachTask):
    """The reach task that also records the arm's peak joint speed and closest approach to the joint limits."""

    def __init__(self, config: ReachConfig, **kwargs: object):
        self.monitor: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.peak_speed_ratio = 0.0
        self.min_limit_margin = np.inf
        super().__init__(config, **kwargs)

    def _reset_internal(self) -> None:
        super()._reset_internal()
        self.peak_speed_ratio = 0.0
        self.min_limit_margin = np.inf

    def record(self) -> None:
        """Fold the current joint positions and speeds into the running extremes."""
        if self.monitor is None:
            return
        qadr, vadr, lower, upper, vlim = self.monitor
        d = self.sim.data._data
        q = d.qpos[qadr]
        self.peak_speed_ratio = max(self.peak_speed_ratio, float(np.max(np.abs(d.qvel[vadr]) / vlim)))
        self.min_limit_margin = min(self.min_limit_margin, float(min(np.min(q - lower), np.min(upper - q))))

    def _pre_action(self, action: np.ndarray, policy_step: bool = False) -> None:
        super()._pre_action(action, policy_step)
        self.record()  # every physics step, so peaks between control ticks are seen


class JointReachEnv(ReachEnv):
    """The reach environment driven by absolute joint-position targets at 20 Hz (for deploying planners).

    Same scene, goal marker, state readout and table-contact counting as :class:`ReachEnv`;
    :meth:`step` takes 7 joint angles (rad), which must lie inside the joint limits. At every
    physics step the peak joint speed (as a fraction of :data:`PANDA_VELOCITY_LIMITS`) and the
    smallest distance to a joint limit are recorded (:attr:`peak_speed_ratio`, :attr:`min_limit_margin`).
    """

    _task_class = _JointReachTask

    def __init__(self, config: JointReachConfig | None = None):
        super().__init__(config or JointReachConfig())
        self.velocity_limits = PANDA_VELOCITY_LIMITS.copy()
        self._substeps = round(self._task.control_timestep / self._task.model_timestep)
        self._kin = PandaKinematics(self.model)
        self._task.monitor = (self._qadr, self._vadr, self.lower, self.upper, self.velocity_limits)

    @property
    def peak_speed_ratio(self) -> float:
        """Largest |q̇_j| / v_max,j over every physics step since the last reset."""
        return self._task.peak_speed_ratio

    @property
    def min_limit_margin(self) -> float:
        """Smallest distance (rad) of any joint to its range over every physics step since the last reset."""
        return self._task.min_limit_margin

    def _anchor_controller(self) -> None:
        ctrl = self.robot.composite_controller.get_controller(ARM_CONTROLLER)
        q = self.joint_pos
        ctrl.interpolator = _LinearRamp(q, self._substeps) if self.config.joint_ramp else None
        ctrl.goal_qpos = q
        self._task.record()

    def step(self, action: np.ndarray) -> None:
        """Apply one control tick: track the absolute joint target ``action`` (7,) rad, inside the joint limits."""
        q = np.asarray(action, dtype=np.float64)
        if q.shape != (7,) or not np.isfinite(q).all():
            raise OscError(f"joint target must be 7 finite angles, got {action!r}")
        if np.any(q < self.lower) or np.any(q > self.upper):
            raise OscError("joint target outside the joint limits")
        self._action[:7] = q
        self._task.step(self._action)
        self._sync()
        self._task.record()
        self.tick += 1

    @property
    def joint_target(self) -> np.ndarray:
        """The joint controller's current target (rad)."""
        return np.array(self.robot.composite_controller.get_controller(ARM_CONTROLLER).goal_qpos, dtype=np.float64)

    @property
    def setpoint(self) -> np.ndarray:
        """Grip-site position of the current joint target (base frame, m)."""
        return self._kin.fk(self.joint_target)
