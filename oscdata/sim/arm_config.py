"""Settings of the Panda reach task: goal region, table, start noise, and the arm's robosuite controller
(``OSC_POSITION`` for the expert, ``JOINT_POSITION`` for deploying joint-space planners)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OscError
from .arm_ik import import_robosuite_quietly

import_robosuite_quietly()

from robosuite.controllers import load_composite_controller_config  # noqa: E402

#: The robosuite body part the arm's controller drives.
ARM_CONTROLLER = "right"


@dataclass(frozen=True)
class ReachConfig:
    """Reach task parameters. Positions in the robot base frame (m), angles in rad."""

    #: Goal region on the table (base frame x forward, y left); the default is 0.4 m x 0.5 m.
    goal_x: tuple[float, float] = (0.30, 0.70)
    goal_y: tuple[float, float] = (-0.25, 0.25)
    #: Height of the goal (grip site target) above the table surface.
    goal_height: float = 0.03
    #: Start configuration noise: uniform in +-init_noise per joint around the home configuration.
    init_noise: float = 0.05
    table_size: tuple[float, float, float] = (0.8, 0.8, 0.05)
    table_height: float = 0.8
    #: Set-point change per unit action (m): the OSC ``output_max``.
    action_scale: float = 0.05
    kp: float = 150.0
    damping_ratio: float = 1.0
    #: Full operational-space inertia (robosuite's ``uncouple_pos_ori=False``): straight, overshoot-free
    #: paths while the orientation is held; the decoupled variant bends paths by about 10 %.
    uncouple_pos_ori: bool = False
    #: Success: grip site within this distance of the goal and slower than ``success_speed``.
    success_radius: float = 0.02
    success_speed: float = 0.01

    def __post_init__(self) -> None:
        for name in ("goal_x", "goal_y"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise OscError(f"reach config {name}: lower bound {lo} above upper bound {hi}")
        positive = ("goal_height", "action_scale", "kp", "damping_ratio", "success_radius", "success_speed")
        for name in positive:
            if not getattr(self, name) > 0:
                raise OscError(f"reach config {name} must be positive, got {getattr(self, name)}")
        if self.init_noise < 0:
            raise OscError(f"reach config init_noise must be >= 0, got {self.init_noise}")

    def controller_config(self) -> dict:
        """robosuite composite controller config: the Panda default with OSC_POSITION on the arm."""
        cfg = load_composite_controller_config(robot="Panda")
        cfg["body_parts"][ARM_CONTROLLER].update(
            {
                "type": "OSC_POSITION",
                "input_max": 1,
                "input_min": -1,
                "output_max": [self.action_scale] * 3,
                "output_min": [-self.action_scale] * 3,
                "kp": self.kp,
                "damping_ratio": self.damping_ratio,
                "impedance_mode": "fixed",
                "input_type": "delta",
                "input_ref_frame": "base",
                "interpolation": None,
                "uncouple_pos_ori": self.uncouple_pos_ori,
            }
        )
        return cfg


#: Panda joint velocity limits (rad/s), Franka Emika datasheet; MuJoCo does not enforce them.
PANDA_VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


@dataclass(frozen=True)
class JointReachConfig(ReachConfig):
    """The reach task with robosuite's ``JOINT_POSITION`` part controller on absolute joint targets.

    The controller is robosuite's computed-torque PD, ``τ = M(q)(kp (q* − q) − kd q̇) + bias``, with
    ``kd = 2 ζ √kp``. With ``joint_ramp`` the target moves linearly from the previous target to the
    new one over the control period (a first-order hold), otherwise it steps at each tick.
    """

    joint_kp: float = 300.0
    joint_damping_ratio: float = 1.0
    joint_ramp: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.joint_kp > 0 and self.joint_damping_ratio > 0):
            raise OscError("joint controller kp and damping ratio must be positive")

    def controller_config(self) -> dict:
        """robosuite composite controller config: the Panda default with JOINT_POSITION (absolute) on the arm."""
        cfg = load_composite_controller_config(robot="Panda")
        cfg["body_parts"][ARM_CONTROLLER].update(
            {
                "type": "JOINT_POSITION",
                "input_type": "absolute",
                "impedance_mode": "fixed",
                "kp": self.joint_kp,
                "damping_ratio": self.joint_damping_ratio,
                "qpos_limits": None,
                "interpolation": None,
            }
        )
        return cfg
