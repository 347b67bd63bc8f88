"""Importing rosbag2, ROS 1 and MCAP recordings through a topic mapping."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
from oscdata.cli.main import app
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from oscdata.errors import FormatError
from oscdata.io.dataset import Dataset
from oscdata.io.mcap import write_episode
from oscdata.io.rosbag_import import import_rosbag, load_mapping
from oscdata.layout import ARM, QUADRUPED
from oscdata.layout.synthetic import random_episode

runner = CliRunner()
PANDA_MAP = Path(str(files("oscdata._schemas").joinpath("mappings/panda.toml")))
A1_MAP = Path(str(files("oscdata._schemas").joinpath("mappings/a1.toml")))


def _arm_messages(ts, n: int, rate_hz: float, t0_ns: int = 1_000_000_000):
    """A 'real robot' arm log: joint names shuffled, 50 Hz, stamps offset from zero."""
    JointState = ts.types["sensor_msgs/msg/JointState"]
    PoseStamped = ts.types["geometry_msgs/msg/PoseStamped"]
    PointStamped = ts.types["geometry_msgs/msg/PointStamped"]
    Float64MultiArray = ts.types["std_msgs/msg/Float64MultiArray"]
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Pose, Point, Quat = (ts.types[f"geometry_msgs/msg/{t}"] for t in ("Pose", "Point", "Quaternion"))
    Layout_, Dim = ts.types["std_msgs/msg/MultiArrayLayout"], ts.types["std_msgs/msg/MultiArrayDimension"]
    order = [3, 0, 6, 1, 5, 2, 4]
    names = [ARM.joint_names[i] for i in order]
    for k in range(n):
        t = t0_ns + int(k * 1e9 / rate_hz)
        stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
        hdr = Header(seq=k, stamp=stamp, frame_id="base") if "seq" in Header.__dataclass_fields__ else \
            Header(stamp=stamp, frame_id="base")
        q = np.array([0.1 * i + 0.01 * k for i in range(7)])
        yield "/joint_states", t, JointState(header=hdr, name=names, position=q[order], velocity=q[order] * 0,
                                             effort=np.zeros(0))
        yield "/ee/pose", t, PoseStamped(header=hdr, pose=Pose(position=Point(x=0.5, y=0.01 * k, z=0.1),
                                                               orientation=Quat(x=1.0, y=0.0, z=0.0, w=0.0)))
        yield "/goal", t, PointStamped(header=hdr, point=Point(x=0.6, y=0.0, z=0.02))
        yield "/action", t, Float64MultiArray(layout=Layout_(dim=[Dim(label="", size=3, stride=3)], data_offset=0),
                                              data=np.array([0.1, 0.2, 0.3]))


def _write_rosbag2(path: Path, n: int = 60) -> Path:
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with Writer2(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, t, msg in _arm_messages(ts, n, 50.0):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msg.__msgtype__, typestore=ts)
            w.write(conns[topic], t, ts.serialize_cdr(msg, msg.__msgtype__))
    return path


def _write_rosbag1(path: Path, n: int = 60) -> Path:
    ts = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as w:
        conns = {}
        for topic, t, msg in _arm_messages(ts, n, 50.0):
            typ = msg.__msgtype__
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=ts)
            w.write(conns[topic], t, ts.serialize_ros1(msg, typ))
    return path


def test_mapping_files_cover_layouts() -> None:
    assert load_mapping(PANDA_MAP).layout is ARM
    assert load_mapping(A1_MAP).layout is QUADRUPED


@pytest.mark.parametrize("kind", ["rosbag2", "rosbag1"])
def test_import_resamples_and_reorders(tmp_path: Path, kind: str) -> None:
    path = _write_rosbag2(tmp_path / "bag2") if kind == "rosbag2" else _write_rosbag1(tmp_path / "log.bag")
    ep = import_rosbag([path], load_mapping(PANDA_MAP))
    # 60 samples at 50 Hz span 1.18 s → 24 ticks at 20 Hz
    assert len(ep) == 24
    # joints come back in layout order although the log shuffled them; resampled linearly in time
    k = np.arange(24) * 2.5  # 20 Hz tick in 50 Hz samples
    expected = np.array([[0.1 * i + 0.01 * kk for i in range(7)] for kk in k], dtype=np.float32)
    np.testing.assert_allclose(ep.data["joint_pos"], expected, atol=1e-6)
    np.testing.assert_allclose(ep.data["ee_quat"][0], [1, 0, 0, 0])
    np.testing.assert_allclose(ep.data["action"][3], [0.1, 0.2, 0.3], rtol=1e-6)
    assert not ep.data["success"].any()


def test_import_own_mcap_round_trips(tmp_path: Path) -> None:
    ep = random_episode(QUADRUPED, 200, seed=3)
    f = tmp_path / "run.mcap"
    write_episode(f, ep)
    back = import_rosbag([f], load_mapping(A1_MAP))
    assert len(back) == len(ep)
    for name in ("joint_pos", "joint_torque", "foot_pos", "contact_force", "contact", "base_pos", "cmd_twist"):
        np.testing.assert_array_equal(back.data[name], ep.data[name], err_msg=name)
    q_ref = ep.data["base_quat"] / np.linalg.norm(ep.data["base_quat"], axis=1, keepdims=True)
    np.testing.assert_allclose(back.data["base_quat"], q_ref, atol=1e-6)


def test_import_cli_and_errors(tmp_path: Path) -> None:
    bag = _write_rosbag2(tmp_path / "bag2")
    out = tmp_path / "imported"
    r = runner.invoke(app, ["import", "rosbag", str(bag), "--mapping", str(PANDA_MAP), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert Dataset(out).num_frames == 24
    bad = tmp_path / "bad.toml"
    bad.write_text(PANDA_MAP.read_text().replace('topic = "/goal"', 'topic = "/target"'))
    r = runner.invoke(app, ["import", "rosbag", str(bag), "--mapping", str(bad), "--out", str(tmp_path / "x")])
    assert r.exit_code == 1 and "/target" in r.output and "not in the log" in r.output
    assert not (tmp_path / "x").exists()
    incomplete = tmp_path / "incomplete.toml"
    incomplete.write_text(PANDA_MAP.read_text().replace("[defaults]\nsuccess = false\n", ""))
    with pytest.raises(FormatError, match="no source or default for field\\(s\\) success"):
        load_mapping(incomplete)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(PANDA_MAP.read_text().replace('field = "point"', 'field = "header.stamp.sec"'))
    r = runner.invoke(app, ["import", "rosbag", str(bag), "--mapping", str(wrong), "--out", str(tmp_path / "y")])
    assert r.exit_code == 1 and "goal_pos" in r.output and "gives 1 values" in r.output
    r = runner.invoke(app, ["import", "rosbag", str(tmp_path / "nope"), "--mapping", str(PANDA_MAP),
                            "--out", str(tmp_path / "z")])
    assert r.exit_code == 1 and "no such file" in r.output
