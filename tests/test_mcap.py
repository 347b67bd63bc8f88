"""MCAP writer and columnar reader: round trips, interoperability, integrity checks, bad input."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from oscdata.errors import DataError, FormatError, RecordError, TopicError
from oscdata.io.mcap import (
    McapFile,
    McapRecoveryWarning,
    check_mcap,
    read_columns,
    read_episode,
    read_topic,
    write_episode,
    write_topics,
)
from oscdata.io.mcap import writer as mcap_writer
from oscdata.io.mcap.topics import TopicData, _vector3, episode_topics, latent_topic, topic_table
from oscdata.io.msgtypes import msg_class, schema_text, typestore
from oscdata.layout import ARM, QUADRUPED, Episode, Field
from oscdata.layout.synthetic import random_episode

QUAD_TICKS = 1500  # three chunks of the quadruped's ~1.6 kB ticks
ARM_TICKS = 400


@pytest.fixture(scope="module")
def quad() -> Episode:
    return random_episode(QUADRUPED, QUAD_TICKS, seed=3)


@pytest.fixture(scope="module")
def quad_file(tmp_path_factory: pytest.TempPathFactory, quad: Episode) -> Path:
    path = tmp_path_factory.mktemp("mcap") / "quad.mcap"
    write_episode(path, quad)
    return path


def _latent(n: int, stride_ns: int, dim: int = 8) -> TopicData:
    rng = np.random.default_rng(7)
    f32 = lambda: rng.normal(size=(n, dim)).astype(np.float32)  # noqa: E731
    return latent_topic(f32(), f32(), f32(), np.array([1, 4], dtype=np.uint32),
                        rng.normal(size=(n, 2)).astype(np.float32), rng.uniform(0, 2 * np.pi, n),
                        np.arange(n) % 5, np.arange(n, dtype=np.int64) * stride_ns)


@pytest.mark.parametrize("layout, ticks", [(QUADRUPED, QUAD_TICKS), (ARM, ARM_TICKS)], ids=["a1", "panda"])
def test_round_trip_is_bit_identical(tmp_path: Path, layout, ticks: int) -> None:
    episode = random_episode(layout, ticks, seed=11)
    episode.meta["note"] = "round trip"
    path = tmp_path / "ep.mcap"
    result = write_episode(path, episode)
    assert result.messages == ticks * len(topic_table(layout))
    back = read_episode(path, layout)
    for f in layout.fields:
        assert back.data[f.name].dtype == episode.data[f.name].dtype, f.name
        assert back.data[f.name].tobytes() == episode.data[f.name].tobytes(), f.name
    assert back.equals(episode)
    assert back.meta == episode.meta


def test_same_episode_gives_identical_bytes(tmp_path: Path, quad: Episode, quad_file: Path) -> None:
    write_episode(tmp_path / "again.mcap", quad)
    assert (tmp_path / "again.mcap").read_bytes() == quad_file.read_bytes()


def test_file_structure(quad_file: Path) -> None:
    with McapFile(quad_file) as f:
        assert f.header.profile == "ros2"
        assert f.statistics is not None and f.statistics.message_count == QUAD_TICKS * 9
        assert len(f.chunks) >= 2 and all(c.compression == "zstd" for c in f.chunks)
        assert all(c.uncompressed_size <= 1 << 20 for c in f.chunks)
        assert all(c.uncompressed_crc for c in f.chunks)
        assert {s.encoding for s in f.schemas.values()} == {"ros2msg"}
        for channel in f.channels.values():
            assert channel.message_encoding == "cdr"
            assert "history: keep_last" in channel.metadata["offered_qos_profiles"]
        assert {c.topic: f.msgtype(c) for c in f.channels.values()}["/feet"] == "oscdata_msgs/msg/FootStates"
    assert check_mcap(quad_file) == []


def test_mcap_library_reads_with_crc_validation(quad_file: Path) -> None:
    with open(quad_file, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages()) == QUAD_TICKS * 9
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) == len(McapFile(quad_file).chunks)
    with open(quad_file, "rb") as fh:  # the streaming reader also checks the data section CRC
        assert sum(1 for _ in NonSeekingReader(fh, validate_crcs=True).iter_messages()) == QUAD_TICKS * 9


def test_mcap_ros2_decodes(quad_file: Path, quad: Episode) -> None:
    with open(quad_file, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        feet = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/feet"])]
    assert len(feet) == QUAD_TICKS
    assert [foot.name for foot in feet[5].feet] == list(QUADRUPED.foot_names)
    assert feet[5].feet[2].force.z == float(quad.data["contact_force"][5, 2, 2])


def test_anyreader_decodes_every_message(quad_file: Path, quad: Episode) -> None:
    counts: dict[str, int] = {}
    with AnyReader([quad_file]) as reader:
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            k = counts.get(conn.topic, 0)
            counts[conn.topic] = k + 1
            assert timestamp == k * QUADRUPED.period_ns
            if conn.topic == "/joint_states":
                assert list(msg.name) == list(QUADRUPED.joint_names)
                assert np.array_equal(msg.position, quad.data["joint_pos"][k].astype(np.float64))
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == timestamp
            elif conn.topic == "/tf":
                (tf,) = msg.transforms
                assert (tf.header.frame_id, tf.child_frame_id) == ("world", "base")
                assert tf.transform.rotation.w == float(quad.data["base_quat"][k, 3])
            elif conn.topic == "/cmd_vel":
                assert msg.twist.angular.z == float(quad.data["cmd_twist"][k, 2])
                assert msg.twist.linear.z == 0.0
    assert counts == {spec.topic: QUAD_TICKS for spec in topic_table(QUADRUPED)}


def test_columns_and_time_range(quad_file: Path, quad: Episode, monkeypatch: pytest.MonkeyPatch) -> None:
    cols = read_columns(quad_file)
    js = cols["/joint_states"]
    assert js.fixed and js.msgtype == "sensor_msgs/msg/JointState"
    assert js["position"].shape == (QUAD_TICKS, 12) and js["position"].dtype == np.float64
    assert np.array_equal(js["stamp"], quad.stamps_ns()) and np.array_equal(js["log_time"], quad.stamps_ns())
    assert js["name"][0].tolist() == list(QUADRUPED.joint_names)
    assert np.array_equal(cols["/feet"]["feet.force"], quad.data["contact_force"].astype(np.float64))
    assert np.array_equal(cols["/feet"]["feet.contact"], quad.data["contact"])

    opened = []
    original = McapFile.chunk_records

    def counting(self: McapFile, chunk, **kw):
        opened.append(chunk.offset)
        return original(self, chunk, **kw)

    monkeypatch.setattr(McapFile, "chunk_records", counting)
    start, end = 100 * QUADRUPED.period_ns, 150 * QUADRUPED.period_ns
    part = read_topic(quad_file, "/base/pose", start_ns=start, end_ns=end)
    assert part.messages == 50 and part["stamp"][0] == start and part["stamp"][-1] == end - QUADRUPED.period_ns
    assert np.array_equal(part["pose.orientation"], quad.data["base_quat"][100:150].astype(np.float64))
    assert len(opened) == 1 < len(McapFile(quad_file).chunks)  # chunks outside the range are skipped


def test_latent_on_its_own_clock(tmp_path: Path, quad: Episode) -> None:
    latent = _latent(QUAD_TICKS // 4, 4 * QUADRUPED.period_ns)
    path = tmp_path / "deploy.mcap"
    write_episode(path, quad, [latent])
    assert check_mcap(path) == []
    assert read_episode(path, QUADRUPED).equals(quad)
    cols = read_topic(path, "/latent")
    assert cols.fixed
    for name in ("mu", "log_var", "z", "drive_value"):
        assert cols[name].tobytes() == latent.arrays[name].tobytes()
    assert cols["drive_dims"].tolist() == [[1, 4]] * len(latent)
    assert np.array_equal(cols["stance_counter"], np.arange(len(latent)) % 5)
    with AnyReader([path]) as reader:
        times = [t for _, t, _ in reader.messages()]
    assert times == sorted(times) and len(times) == QUAD_TICKS * 9 + len(latent)


def test_bad_extra_topic_is_a_data_error(quad: Episode) -> None:
    latent = _latent(10, 10**7)
    mu = latent.arrays["mu"].copy()
    mu[3, 2] = np.nan
    with pytest.raises(DataError, match="mu has NaN or inf at message 3"):
        latent_topic(mu, mu, mu, [0], np.zeros((10, 1)), np.zeros(10), np.zeros(10, np.uint32), latent.stamps_ns)
    with pytest.raises(DataError, match="non-decreasing"):
        latent_topic(latent.arrays["mu"], mu, mu, [0], np.zeros((10, 1)), np.zeros(10), np.zeros(10, np.uint32),
                     latent.stamps_ns[::-1])
    data = {k: v.copy() for k, v in quad.slice(0, 5).data.items()}
    data["base_pos"][1, 0] = np.inf
    with pytest.raises(DataError, match="NaN or inf"):
        Episode(QUADRUPED, data)


def test_failed_write_leaves_no_file(tmp_path: Path, quad: Episode, quad_file: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "out.mcap"
    target.write_bytes(quad_file.read_bytes())

    real = mcap_writer.zstandard.ZstdCompressor

    class Failing:
        """A real compressor that fails on the second chunk, as a full disk would mid-file."""

        def __init__(self, **kw: int) -> None:
            self.inner = real(**kw)
            self.calls = 0

        def compress(self, data: memoryview) -> bytes:
            self.calls += 1
            if self.calls == 2:
                raise OSError("disk full")
            return self.inner.compress(data)

    monkeypatch.setattr(mcap_writer.zstandard, "ZstdCompressor", Failing)
    with pytest.raises(OSError, match="disk full"):
        write_episode(target, quad)
    assert target.read_bytes() == quad_file.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap"]


def test_truncated_file_recovers_complete_chunks(tmp_path: Path, quad: Episode, quad_file: Path) -> None:
    data = quad_file.read_bytes()
    with McapFile(quad_file) as f:
        second = f.chunks[1]
        cut = second.offset + second.length // 2
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    with pytest.warns(McapRecoveryWarning, match=f"break at byte {second.offset} "):
        back = read_episode(path, QUADRUPED)
    assert 0 < len(back) < QUAD_TICKS
    assert back.equals(quad.slice(0, len(back)))
    problems = check_mcap(path)
    assert any("trailing magic" in p for p in problems) and any(str(second.offset) in p for p in problems)

    path.write_bytes(data[:12])
    with pytest.raises(FormatError, match="truncated MCAP: breaks at byte 12"):
        read_episode(path, QUADRUPED)


def test_corruption_is_reported(tmp_path: Path, quad_file: Path) -> None:
    data = bytearray(quad_file.read_bytes())
    with McapFile(quad_file) as f:
        chunk = f.chunks[0]
    data[chunk.data_offset + chunk.compressed_size // 2] ^= 0x55
    path = tmp_path / "flip.mcap"
    path.write_bytes(bytes(data))
    problems = check_mcap(path)
    assert any(f"chunk at byte {chunk.offset}" in p for p in problems)
    assert any("data section CRC mismatch" in p for p in problems)
    with pytest.raises(RecordError, match=rf"damaged chunk record \(opcode 0x06\) at byte {chunk.offset}: CRC") as err:
        read_columns(path)
    assert (err.value.path, err.value.offset, err.value.opcode, err.value.kind) == (path, chunk.offset, 6, "chunk")


def test_damaged_summary_is_read_around_or_refused(tmp_path: Path, quad: Episode, quad_file: Path) -> None:
    data = bytearray(quad_file.read_bytes())
    with McapFile(quad_file) as f:
        summary = f.footer_offset - 1  # the last byte of the summary: inside its summary offsets
    data[summary] ^= 0x01
    path = tmp_path / "summary.mcap"
    path.write_bytes(bytes(data))
    assert "summary CRC mismatch" in check_mcap(path)
    with pytest.warns(McapRecoveryWarning, match="summary CRC mismatch; scanned the data section"):
        assert read_episode(path, QUADRUPED).equals(quad)
    with pytest.raises(FormatError, match="summary CRC mismatch"):
        read_episode(path, QUADRUPED, recover=False)


def test_nothing_to_recover_is_an_error(tmp_path: Path, quad_file: Path) -> None:
    data = quad_file.read_bytes()
    with McapFile(quad_file) as f:
        first = f.chunks[0].offset
    path = tmp_path / "head.mcap"
    path.write_bytes(data[:first + 5])  # definitions and metadata, then the first chunk's prefix cut off
    with pytest.raises(RecordError, match=f"at byte {first}: record cut off") as err:
        read_columns(path)
    assert err.value.offset == first


def test_shortened_message_index_is_caught(tmp_path: Path, quad_file: Path) -> None:
    data = bytearray(quad_file.read_bytes())
    with McapFile(quad_file) as f:
        at = next(iter(f.chunks[0].index_offsets.values()))  # the message index of channel 1 in chunk 0
    entries = at + 9 + 2  # record prefix, channel id: the byte length of the entries
    n = int.from_bytes(data[entries:entries + 4], "little")
    data[entries:entries + 4] = (n - 16).to_bytes(4, "little")  # one entry fewer, record length unchanged
    path = tmp_path / "index.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match="the message indexes list 1499 messages on /joint_states, the statistics "
                                          "say 1500"):
        read_columns(path)
    assert any("1 message(s) missing from the message index" in p for p in check_mcap(path))


def test_statistics_mismatch_is_reported(tmp_path: Path, quad: Episode) -> None:
    path = tmp_path / "x.mcap"
    write_episode(path, quad.slice(0, 10))
    data = bytearray(path.read_bytes())
    at = data.rindex(b"\x0b")  # statistics record: opcode, length, message count
    while int.from_bytes(data[at + 9:at + 17], "little") != 90:
        at = data.rindex(b"\x0b", 0, at)
    data[at + 9:at + 17] = (91).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    problems = check_mcap(path)
    assert any("statistics say 91 messages, the file has 90" in p for p in problems)
    assert any("summary CRC mismatch" in p for p in problems)


def _plain_mcap(path: Path, profile: str, frames: list[str]) -> None:
    """A file from the mcap library's own Writer (schemas and channels inside the chunk)."""
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile=profile, library="test")
        sid = w.register_schema("geometry_msgs/msg/PointStamped", "ros2msg",
                                schema_text("geometry_msgs/msg/PointStamped").encode())
        cid = w.register_channel("/goal", "cdr", sid)
        header, time, point = (msg_class(n) for n in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time",
                                                       "geometry_msgs/msg/Point"))
        for k, frame in enumerate(frames):
            stamped = header(stamp=time(sec=k, nanosec=0), frame_id=frame)
            msg = msg_class("geometry_msgs/msg/PointStamped")(header=stamped, point=point(x=float(k), y=-0.0, z=1.5))
            w.add_message(cid, k * 10**9, bytes(typestore().serialize_cdr(msg, "geometry_msgs/msg/PointStamped")),
                          k * 10**9)
        w.finish()


def test_non_ros2_profile(tmp_path: Path) -> None:
    path = tmp_path / "plain.mcap"
    _plain_mcap(path, "", ["base"] * 3)
    with pytest.raises(FormatError, match="MCAP profile is '', expected 'ros2'"):
        read_columns(path)
    with pytest.raises(FormatError, match="profile"):
        read_episode(path, ARM)
    assert check_mcap(path) == ["profile is '', expected 'ros2'"]


def test_variable_layout_falls_back_to_rosbags(tmp_path: Path) -> None:
    path = tmp_path / "frames.mcap"
    frames = ["base", "world", "camera_link", "base"]
    _plain_mcap(path, "ros2", frames)
    assert check_mcap(path) == []
    cols = read_topic(path, "/goal")
    assert not cols.fixed
    assert cols["header.frame_id"].tolist() == frames
    assert cols["stamp"].tolist() == [k * 10**9 for k in range(4)]
    assert cols["point"].tolist() == [[float(k), -0.0, 1.5] for k in range(4)]
    assert np.signbit(cols["point"][:, 1]).all()

    # same record sizes, different frame ids: the constant-byte check sends it to rosbags too
    _plain_mcap(path, "ros2", ["base", "odom", "base"])
    cols = read_topic(path, "/goal")
    assert not cols.fixed and cols["header.frame_id"].tolist() == ["base", "odom", "base"]


def _write_variant(path: Path, episode: Episode, replace_topic: str | None = None, data: TopicData | None = None,
                   drop: str | None = None) -> None:
    topics = [t for t in episode_topics(episode) if t.spec.topic != drop]
    if replace_topic:
        topics = [data if t.spec.topic == replace_topic else t for t in topics]
    write_topics(path, topics)


def test_layout_mismatches(tmp_path: Path, quad: Episode) -> None:
    short = quad.slice(0, 20)
    path = tmp_path / "v.mcap"
    write_episode(path, short)
    with pytest.raises(FormatError, match="holds a a1 episode, not panda"):
        read_episode(path, ARM)

    _write_variant(path, short, drop="/feet")
    with pytest.raises(TopicError, match="topic /feet is missing") as err:
        read_episode(path, QUADRUPED)
    assert (err.value.path, err.value.topic) == (path, "/feet")

    wrong = TopicData(_vector3("/base/pose", QUADRUPED.field("base_pos"), ""), {"base_pos": short.data["base_pos"]},
                      short.stamps_ns())
    _write_variant(path, short, "/base/pose", wrong)
    with pytest.raises(FormatError, match="/base/pose has type geometry_msgs/msg/Vector3Stamped, the a1 layout "
                                          "expects geometry_msgs/msg/PoseStamped"):
        read_episode(path, QUADRUPED)

    renamed = dataclasses.replace(QUADRUPED, joint_names=tuple(n.upper() for n in QUADRUPED.joint_names))
    write_episode(path, Episode(renamed, short.data))
    with pytest.raises(FormatError, match="joint names .* do not match the a1 layout"):
        read_episode(path, QUADRUPED)

    fields = tuple(dataclasses.replace(f, shape=(11,), elements=f.elements[:11]) if f.frame == "joint" else f
                   for f in QUADRUPED.fields)
    fewer = dataclasses.replace(QUADRUPED, joint_names=QUADRUPED.joint_names[:11], fields=fields)
    write_episode(path, Episode(fewer, {k: v[:, :11] if fewer.field(k).frame == "joint" else v
                                        for k, v in short.data.items()}))
    with pytest.raises(FormatError, match="/joint_states has 11 joints, the a1 layout has 12"):
        read_episode(path, QUADRUPED)

    no_torque = dataclasses.replace(ARM, robot="a1")
    write_episode(path, random_episode(no_torque, 5))
    with pytest.raises(FormatError, match="missing"):
        read_episode(path, QUADRUPED)


def test_unknown_layout_fields_get_a_state_topic(tmp_path: Path) -> None:
    layout = dataclasses.replace(ARM, robot="panda_plus", fields=(
        *ARM.fields, Field("flags", (2, 2), "bool", "none", dtype="bool"), Field("grid", (2, 3), "1", "none")))
    episode = random_episode(layout, 50, seed=5)
    path = tmp_path / "plus.mcap"
    write_episode(path, episode)
    topics = {s.topic: s.msgtype for s in topic_table(layout)}
    assert topics["/state/flags"] == "std_msgs/msg/UInt8MultiArray"
    assert topics["/state/grid"] == "std_msgs/msg/Float64MultiArray"
    assert read_episode(path, layout).equals(episode)


def test_rosbags_written_file_reads_vectorised(tmp_path: Path, quad: Episode) -> None:
    """A rosbag2 MCAP written message by message by rosbags gives the same columns."""
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as BagWriter

    short = quad.slice(0, 30)
    ours = tmp_path / "ours.mcap"
    write_episode(ours, short)
    bag = tmp_path / "bag"
    store = typestore()
    with AnyReader([ours]) as reader, BagWriter(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in reader.connections}
        for conn, t, raw in reader.messages():
            writer.write(conns[conn.topic], t, raw)
    (mcap_file,) = bag.glob("*.mcap")
    assert check_mcap(mcap_file) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        theirs = read_columns(mcap_file)
    mine = read_columns(ours)
    assert all(theirs[t].fixed for t in theirs)
    for topic, cols in mine.items():
        for name, values in cols.items():
            assert np.array_equal(theirs[topic][name], values), (topic, name)
    assert read_episode(mcap_file, QUADRUPED).equals(short)


def test_message_index_bytes_match_the_mcap_record() -> None:
    from mcap.data_stream import RecordBuilder
    from mcap.records import MessageIndex

    times, offsets = np.array([0, 2500000, 5000000], dtype=np.int64), np.array([0, 1579, 3158], dtype=np.int64)
    builder = RecordBuilder()
    MessageIndex(channel_id=7, records=list(zip(times.tolist(), offsets.tolist(), strict=True))).write(builder)
    assert mcap_writer._message_index(7, times, offsets) == builder.end()
