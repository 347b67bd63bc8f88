"""Unitree A1 quadruped layout (12 joints, legs FR FL RR RL, 400 Hz)."""

from __future__ import annotations

from .fields import Field, Layout

LEGS = ("FR", "FL", "RR", "RL")
JOINTS_PER_LEG = ("hip", "thigh", "calf")
#: Joint names as the URDF (and the ROS ``/joint_states`` topic) spells them.
URDF_JOINT_NAMES = tuple(f"{leg}_{j}_joint" for leg in LEGS for j in ("hip", "upper", "lower"))
JOINT_ELEMENTS = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS_PER_LEG)
XYZ = ("x", "y", "z")
FOOT_XYZ = tuple(f"{leg}.{a}" for leg in LEGS for a in XYZ)
TWIST = ("vx", "vy", "wz")

QUADRUPED = Layout(
    robot="a1",
    robot_type="unitree_a1",
    rate_hz=400,
    joint_names=URDF_JOINT_NAMES,
    foot_names=LEGS,
    contact_field="contact",
    base_pose=("base_pos", "base_quat"),
    task="trot following a commanded base twist",
    fields=(
        Field("joint_pos", (12,), "rad", "joint", elements=JOINT_ELEMENTS, vae_input=True, target=True,
              description="joint positions"),
        Field("joint_vel", (12,), "rad/s", "joint", elements=JOINT_ELEMENTS, description="joint velocities"),
        Field("joint_torque", (12,), "N*m", "joint", elements=JOINT_ELEMENTS, vae_input=True, target=True,
              description="joint torques as commanded after clipping to the URDF limits"),
        Field("foot_pos", (4, 3), "m", "base", elements=FOOT_XYZ, vae_input=True, target=True,
              description="toe positions in the base frame"),
        Field("contact_force", (4, 3), "N", "world", elements=FOOT_XYZ, vae_input=True, target=True,
              description="ground reaction force per foot"),
        Field("gravity", (3,), "1", "base", elements=XYZ, vae_input=True, target=True,
              description="unit gravity direction in the base frame"),
        Field("base_lin_vel", (3,), "m/s", "base", elements=XYZ, vae_input=True, target=True,
              description="base linear velocity"),
        Field("base_ang_vel", (3,), "rad/s", "base", elements=XYZ, vae_input=True, target=True,
              description="base angular velocity"),
        Field("base_pos", (3,), "m", "world", elements=XYZ, vae_input=True, target=True,
              description="base position (trunk centre of mass); windows re-express it in the control frame"),
        Field("base_quat", (4,), "1", "world", elements=("x", "y", "z", "w"), vae_input=True, target=True,
              description="base orientation quaternion xyzw; windows turn it into a 6-D rotation"),
        Field("contact", (4,), "bool", "foot", dtype="bool", elements=LEGS, description="foot contact states"),
        Field("cmd_twist", (3,), "m/s, rad/s", "base", elements=TWIST, action=True,
              description="commanded base twist a_k = (v_x, v_y, w_z)"),
        Field("gait_phase", (1,), "cycle", "none", description="expert gait phase in [0, 1)"),
        Field("push_force", (3,), "N", "world", elements=XYZ, description="external force applied to the base"),
    ),
)
