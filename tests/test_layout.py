"""State layouts: shapes, roles, slices and the episode container's checks."""

from __future__ import annotations

import numpy as np
import pytest

from oscdata.errors import DataError, OscError
from oscdata.layout import ARM, QUADRUPED, Episode, get_layout
from oscdata.layout.synthetic import random_episode


def test_quadruped_layout_matches_design() -> None:
    assert QUADRUPED.rate_hz == 400
    assert len(QUADRUPED.joint_names) == 12
    assert QUADRUPED.joint_names[:3] == ("FR_hip_joint", "FR_upper_joint", "FR_lower_joint")
    vae = [f.name for f in QUADRUPED.vae_inputs]
    assert vae == ["joint_pos", "joint_torque", "foot_pos", "contact_force", "gravity", "base_lin_vel",
                   "base_ang_vel", "base_pos", "base_quat"]
    assert "joint_vel" not in vae
    assert QUADRUPED.action.name == "cmd_twist"
    assert QUADRUPED.field("foot_pos").shape == (4, 3)
    assert QUADRUPED.field("contact").dtype == "bool"


def test_arm_layout_matches_design() -> None:
    assert ARM.rate_hz == 20
    assert [f.name for f in ARM.vae_inputs] == ["joint_pos", "ee_pos", "goal_pos"]
    assert [f.name for f in ARM.environment] == ["goal_pos"]
    assert ARM.action.name == "action"


def test_slices_and_names_are_consistent() -> None:
    names = [f.name for f in QUADRUPED.vae_inputs]
    sl = QUADRUPED.slices(names)
    assert sl["joint_pos"] == slice(0, 12)
    assert sl["base_quat"].stop == QUADRUPED.width(names) == len(QUADRUPED.element_names(names))
    assert QUADRUPED.element_names(["foot_pos"])[:2] == ["foot_pos.FR.x", "foot_pos.FR.y"]
    ep = random_episode(QUADRUPED, 10)
    flat = ep.flat(names)
    np.testing.assert_array_equal(flat[:, sl["foot_pos"]], ep.data["foot_pos"].reshape(10, 12))


def test_unknown_field_and_robot_are_clear_errors() -> None:
    with pytest.raises(KeyError, match="no field 'nope'"):
        QUADRUPED.field("nope")
    with pytest.raises(OscError, match="unknown robot"):
        get_layout("spot")


def test_episode_rejects_nan_missing_and_bad_shapes() -> None:
    ep = random_episode(ARM, 5)
    data = dict(ep.data)
    data["ee_pos"] = data["ee_pos"].copy()
    data["ee_pos"][3, 1] = np.nan
    with pytest.raises(DataError, match="ee_pos: NaN or inf at tick 3"):
        Episode(ARM, data)
    data = dict(ep.data)
    del data["goal_pos"]
    with pytest.raises(DataError, match="missing layout field"):
        Episode(ARM, data)
    data = dict(ep.data)
    data["joint_pos"] = np.zeros((5, 6), np.float32)
    with pytest.raises(DataError, match="joint_pos: per-tick shape"):
        Episode(ARM, data)
    data = dict(ep.data)
    data["joint_pos"] = np.zeros((4, 7), np.float32)
    with pytest.raises(DataError, match="different lengths"):
        Episode(ARM, data)


def test_episode_casts_to_layout_dtypes() -> None:
    ep = random_episode(ARM, 4)
    data = {k: v.astype(np.float64) if v.dtype == np.float32 else v for k, v in ep.data.items()}
    data["success"] = np.zeros(4, dtype=np.int64)
    e2 = Episode(ARM, data)
    assert e2.data["joint_pos"].dtype == np.float32
    assert e2.data["success"].shape == (4, 1) and e2.data["success"].dtype == np.bool_
