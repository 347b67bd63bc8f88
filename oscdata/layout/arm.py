"""Franka Panda arm layout (7 joints, 20 Hz)."""

from __future__ import annotations

from .fields import Field, Layout

JOINT_ELEMENTS = tuple(f"joint{i}" for i in range(1, 8))
#: Joint names as robosuite's Panda model (and the ROS ``/joint_states`` topic) spells them.
URDF_JOINT_NAMES = tuple(f"robot0_joint{i}" for i in range(1, 8))
XYZ = ("x", "y", "z")

ARM = Layout(
    robot="panda",
    robot_type="franka_panda",
    rate_hz=20,
    joint_names=URDF_JOINT_NAMES,
    task="reach the goal marked on the table",
    fields=(
        Field("joint_pos", (7,), "rad", "joint", elements=JOINT_ELEMENTS, vae_input=True, target=True,
              description="joint positions"),
        Field("joint_vel", (7,), "rad/s", "joint", elements=JOINT_ELEMENTS, description="joint velocities"),
        Field("ee_pos", (3,), "m", "base", elements=XYZ, vae_input=True, target=True,
              description="end-effector position in the robot base frame"),
        Field("ee_quat", (4,), "1", "base", elements=("x", "y", "z", "w"),
              description="end-effector orientation quaternion xyzw in the robot base frame"),
        Field("goal_pos", (3,), "m", "base", elements=XYZ, vae_input=True, target=True, environment=True,
              description="goal position on the table surface, robot base frame"),
        Field("action", (3,), "1", "base", elements=XYZ, action=True,
              description="expert action: normalised change of the OSC position set-point (x 0.05 m, base frame)"),
        Field("success", (1,), "bool", "none", dtype="bool", description="goal reached and settled"),
    ),
)
