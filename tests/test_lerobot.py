"""LeRobot v3.0 I/O: golden reference, schemas, stats, round trips, roll-over, validator and errors."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from oscdata.errors import DataError, FormatError, NotADatasetError, OscError
from oscdata.io.lerobot import LeRobotReader, LeRobotWriter, read_lerobot, validate_lerobot, write_lerobot
from oscdata.io.lerobot.features import STAT_KEYS, features_for_layout
from oscdata.io.lerobot.stats import QUANTILE_KEYS, QUANTILES, _edges, aggregate_stats, feature_stats
from oscdata.layout import ARM, QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode

GOLDEN = Path(__file__).parent / "data" / "lerobot-v3.0-golden"
DATA0 = "data/chunk-000/file-000.parquet"
META0 = "meta/episodes/chunk-000/file-000.parquet"


def _arm_episodes(n: int = 3, base: int = 40) -> list[Episode]:
    eps = [random_episode(ARM, base + 7 * i, seed=i) for i in range(n)]
    for ep in eps:  # the arm's goal is constant within an episode
        ep.data["goal_pos"][:] = ep.data["goal_pos"][0]
    return eps


@pytest.fixture(scope="module")
def arm_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("arm") / "lerobot"
    write_lerobot(root, ARM, _arm_episodes())
    return root


def _column_values(table: pa.Table, name: str) -> np.ndarray:
    col = table[name].combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), -1)
    return col.to_numpy(zero_copy_only=False)


# golden reference


def test_golden_validates_clean() -> None:
    assert validate_lerobot(GOLDEN) == []


def test_stats_recomputed_from_golden_data_reproduce_its_stats() -> None:
    info = json.loads((GOLDEN / "meta/info.json").read_text())
    data = pq.read_table(GOLDEN / DATA0)
    eps = pq.read_table(GOLDEN / META0)
    per_episode = []
    for i, (lo, hi) in enumerate(zip(eps["dataset_from_index"].to_pylist(), eps["dataset_to_index"].to_pylist(),
                                     strict=True)):
        stats = {}
        for name in data.column_names:
            values = _column_values(data, name)[lo:hi]
            if name == "timestamp":  # lerobot computes it from the float64 k/fps before the float32 cast
                values = _column_values(data, "frame_index")[lo:hi] / info["fps"]
            stats[name] = feature_stats(values, name)
            for key in STAT_KEYS:
                golden = np.asarray(eps[f"stats/{name}/{key}"][i].as_py(), dtype=np.float64)
                ours = np.asarray(stats[name][key], dtype=np.float64)
                np.testing.assert_allclose(ours, golden, rtol=1e-6, atol=1e-12, err_msg=f"episode {i} {name} {key}")
        per_episode.append(stats)
    golden_stats = json.loads((GOLDEN / "meta/stats.json").read_text())
    agg = aggregate_stats(per_episode)
    assert set(agg) == set(golden_stats)
    for name, st in golden_stats.items():
        assert set(st) == set(STAT_KEYS)
        for key, value in st.items():
            np.testing.assert_allclose(np.asarray(agg[name][key], dtype=np.float64), np.asarray(value, dtype=float),
                                       rtol=1e-6, atol=1e-12, err_msg=f"{name} {key}")


def _type_kind(t: pa.DataType) -> tuple[str, pa.DataType]:
    if pa.types.is_fixed_size_list(t):
        return ("fixed_size_list", t.value_type)
    return (str(t), t)


def test_data_schema_matches_golden(arm_root: Path) -> None:
    golden, ours = pq.read_schema(GOLDEN / DATA0), pq.read_schema(arm_root / DATA0)
    shared = [n for n in golden.names if n in ours.names]
    assert shared == golden.names  # same feature names exist for the arm (action differs only in width)
    for name in shared:
        assert _type_kind(ours.field(name).type) == _type_kind(golden.field(name).type), name
    assert set(ours.metadata) == set(golden.metadata) == {b"huggingface"}
    g_hf = json.loads(golden.metadata[b"huggingface"])["info"]["features"]
    o_hf = json.loads(ours.metadata[b"huggingface"])["info"]["features"]
    assert list(o_hf) == ours.names
    for name in shared:
        assert {k: v for k, v in o_hf[name].items() if k != "length"} == {
            k: v for k, v in g_hf[name].items() if k != "length"}, name
    pf = pq.ParquetFile(arm_root / DATA0)
    assert pf.metadata.num_row_groups == 3 and [pf.metadata.row_group(i).num_rows for i in range(3)] == [40, 47, 54]
    assert {pf.metadata.row_group(0).column(i).compression for i in range(pf.metadata.num_columns)} == {"SNAPPY"}


def test_episodes_schema_matches_golden(arm_root: Path) -> None:
    golden, ours = pq.read_schema(GOLDEN / META0), pq.read_schema(arm_root / META0)
    assert [n for n in ours.names if n in golden.names] == golden.names
    for name in golden.names:
        assert ours.field(name).type == golden.field(name).type, name
    for name in ours.names:
        if name not in golden.names:  # the arm's extra features: same column types as the golden's kinds
            assert name.startswith(("stats/observation.joint_vel/", "stats/observation.ee_quat/")), name
            stat = name.rsplit("/", 1)[1]
            assert ours.field(name).type == golden.field(f"stats/observation.state/{stat}").type
    assert ours.names[-2:] == ["meta/episodes/chunk_index", "meta/episodes/file_index"]


def test_tasks_schema_matches_golden(arm_root: Path) -> None:
    golden, ours = pq.read_table(GOLDEN / "meta/tasks.parquet"), pq.read_table(arm_root / "meta/tasks.parquet")
    g_meta, o_meta = json.loads(golden.schema.metadata[b"pandas"]), json.loads(ours.schema.metadata[b"pandas"])
    assert set(o_meta) == set(g_meta)
    assert [c["field_name"] for c in o_meta["columns"]] == ours.column_names
    (g_index,), (o_index,) = g_meta["index_columns"], o_meta["index_columns"]
    assert o_index == "task"
    assert ours.schema.field("task_index").type == golden.schema.field("task_index").type == pa.int64()
    assert ours.schema.field(o_index).type == golden.schema.field(g_index).type
    assert ours[o_index].to_pylist() == [ARM.task] and ours["task_index"].to_pylist() == [0]


# feature mapping and info.json


def test_feature_mapping_quadruped() -> None:
    specs = {s.name: s for s in features_for_layout(QUADRUPED)}
    assert list(specs) == ["observation.state", "action", "observation.joint_vel", "observation.contact",
                           "observation.gait_phase", "observation.push_force"]
    state = specs["observation.state"]
    assert state.dtype == "float32" and state.size == 64
    assert list(state.names) == QUADRUPED.element_names([f.name for f in QUADRUPED.vae_inputs])
    assert state.names[0] == "joint_pos.FR_hip" and "foot_pos.RL.z" in state.names
    assert specs["observation.contact"].dtype == "bool" and specs["observation.contact"].shape == (4,)
    assert specs["observation.gait_phase"].shape == (1,)
    assert list(specs["action"].names) == ["cmd_twist.vx", "cmd_twist.vy", "cmd_twist.wz"]
    covered = [p.field for s in specs.values() for p in s.parts]
    assert sorted(covered) == sorted(QUADRUPED.names)


def test_feature_mapping_arm_and_info(arm_root: Path) -> None:
    info = json.loads((arm_root / "meta/info.json").read_text())
    golden = json.loads((GOLDEN / "meta/info.json").read_text())
    assert list(info) == list(golden)
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20 and isinstance(info["fps"], int)
    assert info["total_episodes"] == 3 and info["total_frames"] == 40 + 47 + 54 and info["total_tasks"] == 1
    assert info["splits"] == {"train": "0:3"} and info["video_path"] is None
    assert info["robot_type"] == "franka_panda"
    assert {k: info[k] for k in ("chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path")} == {
        k: golden[k] for k in ("chunks_size", "data_files_size_in_mb", "video_files_size_in_mb", "data_path")}
    feats = info["features"]
    assert list(feats) == ["observation.state", "observation.environment_state", "action", "observation.joint_vel",
                           "observation.ee_quat", "next.success", "timestamp", "frame_index", "episode_index",
                           "index", "task_index"]
    assert feats["observation.state"]["names"] == [f"joint_pos.joint{i}" for i in range(1, 8)] + [
        "ee_pos.x", "ee_pos.y", "ee_pos.z"]
    assert feats["observation.environment_state"] == {"dtype": "float32", "shape": [3],
                                                      "names": ["goal_pos.x", "goal_pos.y", "goal_pos.z"]}
    assert feats["next.success"]["dtype"] == "bool" and feats["next.success"]["shape"] == [1]
    for name in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert feats[name] == golden["features"][name]
    stats = json.loads((arm_root / "meta/stats.json").read_text())
    assert list(stats) == list(feats) and all(list(s) == list(STAT_KEYS) for s in stats.values())
    assert stats["index"]["count"] == [141] and len(stats["observation.state"]["q99"]) == 10
    assert stats["next.success"]["min"] in ([False], [True])


# round trips and roll-over


@pytest.mark.parametrize("layout,length", [(QUADRUPED, 120), (ARM, 30)])
def test_round_trip_bit_identical(tmp_path: Path, layout, length: int) -> None:
    eps = [random_episode(layout, length + 13 * i, seed=10 + i) for i in range(3)]
    eps[1].task = "a second task"
    info = write_lerobot(tmp_path / "lr", layout, eps)
    assert info["total_tasks"] == 2
    assert validate_lerobot(tmp_path / "lr", layout) == []
    back = list(read_lerobot(tmp_path / "lr", layout))
    assert len(back) == 3 and all(a.equals(b) for a, b in zip(eps, back, strict=True))
    for name in layout.names:
        assert back[0].data[name].dtype == layout.field(name).np_dtype
    reader = LeRobotReader(tmp_path / "lr", layout)
    assert reader.num_episodes == 3 and reader.info["total_frames"] == sum(map(len, eps))
    assert reader.read_episode(2).equals(eps[2]) and reader.read_episode(0).equals(eps[0])
    assert [e.task for e in reader.episodes()] == [layout.task, "a second task", layout.task]


def test_rollover_small_files(tmp_path: Path) -> None:
    eps = [random_episode(QUADRUPED, 150 + 10 * i, seed=i) for i in range(7)]
    root = tmp_path / "lr"
    write_lerobot(root, QUADRUPED, eps, data_file_size_mb=0.06, chunks_size=2)
    files = sorted(p.relative_to(root).as_posix() for p in (root / "data").glob("*/*.parquet"))
    assert len(files) >= 3
    assert files[:3] == ["data/chunk-000/file-000.parquet", "data/chunk-000/file-001.parquet",
                         "data/chunk-001/file-000.parquet"]
    for f in files:  # every file holds whole episodes, and at least one
        assert pq.ParquetFile(root / f).metadata.num_row_groups >= 1
    assert validate_lerobot(root, QUADRUPED) == []
    assert all(a.equals(b) for a, b in zip(eps, read_lerobot(root, QUADRUPED), strict=True))
    meta = pq.read_table(root / META0)
    assert meta["dataset_from_index"].to_pylist()[1:] == meta["dataset_to_index"].to_pylist()[:-1]
    info = json.loads((root / "meta/info.json").read_text())
    assert info["data_files_size_in_mb"] == 0.06 and info["chunks_size"] == 2


def test_rollover_of_episode_metadata(tmp_path: Path) -> None:
    eps = [random_episode(ARM, 3 + i % 4, seed=i) for i in range(60)]
    root = tmp_path / "lr"
    write_lerobot(root, ARM, eps, data_file_size_mb=0.05)
    meta_files = sorted((root / "meta/episodes").glob("*/*.parquet"))
    data_files = sorted((root / "data").glob("*/*.parquet"))
    assert len(meta_files) >= 2 and len(data_files) >= 1
    assert len({pq.read_schema(f) for f in meta_files}) == 1
    assert validate_lerobot(root, ARM) == []
    assert all(a.equals(b) for a, b in zip(eps, read_lerobot(root, ARM), strict=True))


def test_no_complete_looking_files_before_finalize(tmp_path: Path) -> None:
    root = tmp_path / "lr"
    writer = LeRobotWriter(root, ARM)
    writer.add_episode(random_episode(ARM, 20))
    assert not (root / "meta/info.json").exists()
    assert list((root / "data").glob("*/*.parquet")) == []
    assert len(list((root / "data").glob("*/.file-000.parquet.*.tmp"))) == 1
    with pytest.raises(NotADatasetError):
        LeRobotReader(root, ARM)
    writer.finalize()
    assert validate_lerobot(root, ARM) == []
    assert list(root.rglob(".*.tmp")) == []


def test_writer_context_aborts_on_error(tmp_path: Path) -> None:
    root = tmp_path / "lr"
    with pytest.raises(RuntimeError), LeRobotWriter(root, ARM) as writer:
        writer.add_episode(random_episode(ARM, 20))
        raise RuntimeError("boom")
    assert not root.exists()


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(OscError, match="not an empty directory"):
        LeRobotWriter(tmp_path / "full", ARM)
    with pytest.raises(OscError, match="fps"):
        LeRobotWriter(tmp_path / "a", ARM, fps=30)
    writer = LeRobotWriter(tmp_path / "b", ARM)
    with pytest.raises(DataError, match="robot a1"):
        writer.add_episode(random_episode(QUADRUPED, 10))
    ep = random_episode(ARM, 10)
    ep.data["joint_pos"][3, 2] = np.nan  # corrupted after the episode's own check
    with pytest.raises(DataError, match="NaN"):
        writer.add_episode(ep)
    assert writer.num_episodes == 0 and writer.info()["total_tasks"] == 0
    with pytest.raises(DataError, match="no episodes"):
        writer.finalize()
    with pytest.raises(DataError, match="NaN or inf"):
        feature_stats(np.array([[1.0], [np.inf]], dtype=np.float32))


# quantiles from sorted columns equal lerobot's histogram procedure on the same edges


def _histogram_quantiles(values: np.ndarray) -> dict[str, np.ndarray]:
    edges = _edges(values.min(axis=0), values.max(axis=0))
    n = len(values)
    out: dict[str, list[float]] = {k: [] for k in QUANTILE_KEYS}
    for j in range(values.shape[1]):
        e = edges[j]
        cum = np.cumsum(np.histogram(values[:, j], bins=e)[0].astype(np.float64))
        for key, q in zip(QUANTILE_KEYS, QUANTILES, strict=True):
            t = q * n
            i = int(np.searchsorted(cum, t))
            if i == 0:
                out[key].append(float(e[0]))
            else:
                frac = (t - cum[i - 1]) / (cum[i] - cum[i - 1])
                out[key].append(float(e[i]) + frac * float(e[i + 1] - e[i]))
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("values", [
    np.random.default_rng(0).normal(size=(4000, 5)).astype(np.float32),
    (1000 + np.random.default_rng(1).normal(size=(4000, 3)) * 1e-3).astype(np.float32),
    np.full((300, 2), 0.25, dtype=np.float32),
    np.random.default_rng(2).integers(-3, 4, size=(5000, 3)).astype(np.float32),
    (np.arange(3001) / 400.0)[:, None],
    (0.5 + np.float32(1e-7) * np.random.default_rng(3).integers(0, 3, size=(2000, 2))).astype(np.float32),
    np.random.default_rng(4).random((999, 4)) < 0.1,
    np.arange(100, 5100, dtype=np.int64)[:, None],
])
def test_quantiles_equal_histogram_procedure(values: np.ndarray) -> None:
    stats = feature_stats(values)
    work = values.astype(np.float64) if values.dtype.kind in "biu" else values
    for key, want in _histogram_quantiles(work).items():
        assert np.array_equal(stats[key], want), key


# validator: each corruption is named


def _rewrite(root: Path, rel: str, fn: Callable[[pa.Table], pa.Table]) -> None:
    table = fn(pq.read_table(root / rel))
    pq.write_table(table, root / rel)


def _set_column(name: str, fn: Callable[[np.ndarray], np.ndarray]) -> Callable[[pa.Table], pa.Table]:
    def apply(t: pa.Table) -> pa.Table:
        i = t.column_names.index(name)
        return t.set_column(i, t.schema.field(i), pa.array(fn(t[name].to_numpy().copy()), t.schema.field(i).type))
    return apply


def _edit_json(rel: str, fn: Callable[[dict], None]) -> Callable[[Path], None]:
    def apply(root: Path) -> None:
        d = json.loads((root / rel).read_text())
        fn(d)
        (root / rel).write_text(json.dumps(d))
    return apply


def _data(fn: Callable[[pa.Table], pa.Table]) -> Callable[[Path], None]:
    return lambda root: _rewrite(root, DATA0, fn)


def _meta(fn: Callable[[pa.Table], pa.Table]) -> Callable[[Path], None]:
    return lambda root: _rewrite(root, META0, fn)


def _bump(i: int, by: int = 1) -> Callable[[np.ndarray], np.ndarray]:
    def f(a: np.ndarray) -> np.ndarray:
        a[i] += by
        return a
    return f


def _split_data_file(root: Path) -> None:
    table = pq.read_table(root / DATA0)
    pq.write_table(table.slice(0, 20), root / DATA0)
    pq.write_table(table.slice(20), root / "data/chunk-000/file-001.parquet")


def _wrong_state_type(t: pa.Table) -> pa.Table:
    i = t.column_names.index("observation.state")
    return t.set_column(i, "observation.state", t["observation.state"].cast(pa.list_(pa.float64(), 10)))


def _swap_episodes(a: np.ndarray) -> np.ndarray:
    return np.where(a == 0, 1, np.where(a == 1, 0, a))


def _stats_column(name: str, fn: Callable[[list], list]) -> Callable[[pa.Table], pa.Table]:
    def apply(t: pa.Table) -> pa.Table:
        i = t.column_names.index(name)
        return t.set_column(i, t.schema.field(i), pa.array(fn(t[name].to_pylist()), t.schema.field(i).type))
    return apply


def _split_meta_file_with_other_schema(root: Path) -> None:
    table = pq.read_table(root / META0)
    pq.write_table(table.slice(0, 2), root / META0)
    pq.write_table(table.slice(2).drop_columns(["stats/index/q50"]), root / "meta/episodes/chunk-000/file-001.parquet")


def _tasks_without_pandas(root: Path) -> None:
    t = pq.read_table(root / "meta/tasks.parquet")
    pq.write_table(t.replace_schema_metadata(None), root / "meta/tasks.parquet")


def _truncate(rel: str) -> Callable[[Path], None]:
    def apply(root: Path) -> None:
        raw = (root / rel).read_bytes()
        (root / rel).write_bytes(raw[: len(raw) // 2])
    return apply


CORRUPTIONS: dict[str, tuple[Callable[[Path], None], str]] = {
    "version": (_edit_json("meta/info.json", lambda d: d.update(codebase_version="v2.1")), "codebase_version"),
    "total_frames": (_edit_json("meta/info.json", lambda d: d.update(total_frames=d["total_frames"] + 1)),
                     "total_frames"),
    "total_episodes": (_edit_json("meta/info.json", lambda d: d.update(total_episodes=4)), "total_episodes"),
    "total_tasks": (_edit_json("meta/info.json", lambda d: d.update(total_tasks=2)), "total_tasks"),
    "fps_float": (_edit_json("meta/info.json", lambda d: d.update(fps=20.0)), "fps"),
    "splits": (_edit_json("meta/info.json", lambda d: d.update(splits={"train": "0:2"})), "splits"),
    "missing_key": (_edit_json("meta/info.json", lambda d: d.pop("data_path")), "data_path missing"),
    "v21_key": (_edit_json("meta/info.json", lambda d: d.update(total_chunks=1)), "total_chunks"),
    "slash_name": (_edit_json("meta/info.json", lambda d: d["features"].update(
        {"observation/extra": {"dtype": "float32", "shape": [1], "names": None}})), "contains '/'"),
    "feature_dropped": (_edit_json("meta/info.json", lambda d: d["features"].pop("observation.joint_vel")),
                        "observation.joint_vel are not features"),
    "default_feature": (_edit_json("meta/info.json", lambda d: d["features"]["index"].update(dtype="int32")),
                        "default feature index"),
    "names_count": (_edit_json("meta/info.json", lambda d: d["features"]["action"].update(names=["a"])),
                    "feature action"),
    "extra_column": (_data(lambda t: t.append_column("__index_level_0__", pa.array(np.arange(t.num_rows)))),
                     "__index_level_0__"),
    "missing_column": (_data(lambda t: t.drop_columns(["observation.ee_quat"])), "observation.ee_quat missing"),
    "column_type": (_data(_wrong_state_type), "column observation.state has type"),
    "index": (_data(_set_column("index", _bump(5))), "index is not the row position"),
    "frame_index": (_data(_set_column("frame_index", _bump(45))), "frame_index"),
    "timestamp": (_data(_set_column("timestamp", lambda a: a * np.float32(1.5))), "timestamp"),
    "task_index": (_data(_set_column("task_index", _bump(3, 4))), "task_index 4"),
    "episode_order": (_data(_set_column("episode_index", _swap_episodes)), "episode_index runs"),
    "episode_not_contiguous": (_data(_set_column("episode_index", _bump(10))), "not contiguous"),
    "split_file": (_split_data_file, "split across data files"),
    "stray_partial": (lambda root: (root / "data/chunk-000/file-001.parquet.partial").write_bytes(b"PAR1"),
                      "stray file"),
    "truncated_data": (_truncate(DATA0), "unreadable parquet"),
    "data_file_index": (_meta(_set_column("data/file_index", _bump(2))), "data/file_index"),
    "from_index": (_meta(_set_column("dataset_from_index", _bump(1))), "dataset_from_index"),
    "length": (_meta(_set_column("length", _bump(1))), "length"),
    "meta_file_index": (_meta(_set_column("meta/episodes/file_index", _bump(0))), "do not point at this file"),
    "meta_row_order": (_meta(lambda t: t.take([1, 0, 2])), "rows are not episodes"),
    "meta_stats_missing": (_meta(lambda t: t.drop_columns(["stats/action/q99"])), "stats/action/q99 missing"),
    "meta_tasks": (_meta(_stats_column("tasks", lambda v: [["other"]] + v[1:])), "tasks ['other']"),
    "meta_stats_min": (_meta(_stats_column("stats/observation.state/min", lambda v: [[x - 1 for x in v[0]]] + v[1:])),
                       "stats/observation.state/min or max disagrees"),
    "meta_stats_count": (_meta(_stats_column("stats/action/count", lambda v: [[1]] + v[1:])), "stats/action/count"),
    "meta_stats_shape": (_meta(_stats_column("stats/action/mean", lambda v: [x[:2] for x in v])),
                         "stats/action/mean has shape"),
    "meta_schema_differs": (_split_meta_file_with_other_schema, "schema differs"),
    "tasks_no_pandas": (_tasks_without_pandas, "pandas schema metadata missing"),
    "tasks_index": (lambda root: _rewrite(root, "meta/tasks.parquet", _set_column("task_index", _bump(0))),
                    "task_index is not 0..0"),
    "tasks_missing": (lambda root: (root / "meta/tasks.parquet").unlink(), "meta/tasks.parquet: missing"),
    "stats_missing": (lambda root: (root / "meta/stats.json").unlink(), "meta/stats.json: missing"),
    "stats_feature": (_edit_json("meta/stats.json", lambda d: d.pop("timestamp")), "feature timestamp missing"),
    "stats_key": (_edit_json("meta/stats.json", lambda d: d["action"].pop("q01")), "stat q01 missing"),
    "stats_shape": (_edit_json("meta/stats.json", lambda d: d["action"].update(mean=[0.0])), "action/mean: shape"),
    "stats_count": (_edit_json("meta/stats.json", lambda d: d["index"].update(count=[7])), "index: count"),
    "stats_mean": (_edit_json("meta/stats.json", lambda d: d["action"]["mean"].__setitem__(0, 9.0)),
                   "action: mean disagree"),
    "stats_nan": (_edit_json("meta/stats.json", lambda d: d["action"]["std"].__setitem__(0, float("nan"))),
                  "action/std: NaN"),
    "no_info": (lambda root: (root / "meta/info.json").unlink(), "meta/info.json: missing"),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_validator_names_each_corruption(arm_root: Path, tmp_path: Path, name: str) -> None:
    root = tmp_path / "lr"
    shutil.copytree(arm_root, root)
    corrupt, expected = CORRUPTIONS[name]
    corrupt(root)
    problems = validate_lerobot(root, ARM)
    assert problems, name
    assert any(expected in p for p in problems), problems


def test_validator_checks_layout(arm_root: Path, tmp_path: Path) -> None:
    problems = validate_lerobot(arm_root, QUADRUPED)
    assert any("not part of the a1 layout" in p for p in problems)
    assert any("fps 20 differs" in p for p in problems)
    assert validate_lerobot(tmp_path / "nope") == [f"{tmp_path / 'nope'}: not a directory"]


# reader errors


def test_reader_errors(arm_root: Path, tmp_path: Path) -> None:
    with pytest.raises(NotADatasetError, match="not a directory"):
        read_lerobot(tmp_path / "nope", ARM)
    with pytest.raises(NotADatasetError, match="no meta/info.json"):
        read_lerobot(tmp_path, ARM)
    with pytest.raises(FormatError, match="fps 20 does not match"):
        read_lerobot(arm_root, QUADRUPED)
    root = tmp_path / "lr"
    shutil.copytree(arm_root, root)
    _edit_json("meta/info.json", lambda d: d.update(codebase_version="v2.1"))(root)
    with pytest.raises(FormatError, match="codebase_version 'v2.1'"):
        read_lerobot(root, ARM)
    _edit_json("meta/info.json", lambda d: d.update(codebase_version="v3.0"))(root)
    _edit_json("meta/info.json", lambda d: d["features"]["observation.state"].update(shape=[9]))(root)
    with pytest.raises(FormatError, match="feature observation.state does not match the panda layout"):
        read_lerobot(root, ARM)
    shutil.rmtree(root)
    shutil.copytree(arm_root, root)
    _rewrite(root, DATA0, _wrong_state_type)
    with pytest.raises(FormatError, match="column observation.state has type"):
        list(read_lerobot(root, ARM))
    _truncate(DATA0)(root)
    with pytest.raises(FormatError, match="unreadable data parquet"):
        list(read_lerobot(root, ARM))
    (root / "meta/info.json").write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        read_lerobot(root, ARM)
    for exc in (NotADatasetError, FormatError):
        assert issubclass(exc, OscError)
