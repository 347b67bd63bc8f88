"""Dataset directories: atomic commit, resume, manifest, validation, conversion and the CLI."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from oscdata.cli.main import app
from typer.testing import CliRunner

from oscdata.errors import NotADatasetError, OscError
from oscdata.io.dataset import Dataset, DatasetBuilder, write_dataset
from oscdata.io.hashing import content_hash
from oscdata.io.validate import validate_dataset
from oscdata.layout import ARM, QUADRUPED
from oscdata.layout.synthetic import random_episode

runner = CliRunner()

GEN = {"name": "test", "config": {"n": 3}}
META = {"seeds": {"dataset": 0}, "robot_model": {"file": "none", "sha256": None}}


def make(tmp: Path, layout=ARM, n: int = 3, length: int = 40, name: str = "ds", **kw) -> Path:
    eps = [random_episode(layout, length + i, seed=i) for i in range(n)]
    return write_dataset(tmp / name, layout, eps, generator=GEN, **META, **kw)


def test_write_and_read_back_both_formats(tmp_path: Path) -> None:
    eps = [random_episode(QUADRUPED, 120 + 7 * i, seed=i) for i in range(3)]
    root = write_dataset(tmp_path / "q", QUADRUPED, eps, generator=GEN, **META)
    ds = Dataset(root)
    assert ds.num_episodes == 3 and ds.num_frames == sum(len(e) for e in eps)
    assert ds.content_hash == content_hash(eps)
    for source in ("mcap", "lerobot"):
        back = list(ds.episodes(source))
        assert all(a.equals(b) for a, b in zip(eps, back, strict=True)), source
    assert (root / "README.md").read_text().startswith("---\n")
    assert validate_dataset(root) == []
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())


def test_same_data_same_hash_and_identical_files(tmp_path: Path) -> None:
    a, b = make(tmp_path, name="a"), make(tmp_path, name="b")
    ma, mb = json.loads((a / "manifest.json").read_text()), json.loads((b / "manifest.json").read_text())
    assert ma["content_hash"] == mb["content_hash"]
    for f in sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file() and p.name not in ("manifest.json",
                                                                                              "README.md")):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def test_interrupted_build_is_invisible_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "r"
    eps = [random_episode(ARM, 30, seed=i) for i in range(4)]
    b = DatasetBuilder(out, ARM, generator=GEN, **META)
    b.add_episode(0, eps[0])
    b.add_episode(1, eps[1])
    del b  # simulated interruption: nothing under the final name
    assert not out.exists()
    b2 = DatasetBuilder(out, ARM, generator=GEN, **META)
    assert b2.completed() == {0, 1}
    b2.add_episode(2, eps[2])
    b2.add_episode(3, eps[3])
    b2.commit()
    assert Dataset(out).content_hash == content_hash(eps)
    changed = DatasetBuilder(tmp_path / "r2", ARM, generator={"name": "test", "config": {"n": 4}}, **META)
    assert changed.completed() == set()


def test_commit_refuses_gaps_and_existing_output(tmp_path: Path) -> None:
    b = DatasetBuilder(tmp_path / "g", ARM, generator=GEN, **META)
    b.add_episode(1, random_episode(ARM, 10))
    with pytest.raises(OscError, match="episodes missing: \\[0\\]"):
        b.commit()
    root = make(tmp_path, name="exists")
    with pytest.raises(OscError, match="already exists"):
        make(tmp_path, name="exists")
    make(tmp_path, name="exists", overwrite=True, n=2)
    assert Dataset(root).num_episodes == 2


def test_not_a_dataset_errors(tmp_path: Path) -> None:
    with pytest.raises(NotADatasetError, match="no such directory"):
        Dataset(tmp_path / "missing")
    with pytest.raises(NotADatasetError, match="no manifest.json"):
        Dataset(tmp_path)
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(NotADatasetError, match="it is a file"):
        Dataset(tmp_path / "f.txt")


def test_validate_catches_hash_mismatch_and_schema_problems(tmp_path: Path) -> None:
    root = make(tmp_path)
    m = json.loads((root / "manifest.json").read_text())
    m["content_hash"] = "sha256:" + "0" * 64
    (root / "manifest.json").write_text(json.dumps(m))
    problems = validate_dataset(root)
    assert any("content hash" in p and "does not match" in p for p in problems)
    m["counts"]["frames"] = "many"
    (root / "manifest.json").write_text(json.dumps(m))
    assert any("counts/frames" in p for p in validate_dataset(root))


def test_validate_catches_corrupt_mcap(tmp_path: Path) -> None:
    root = make(tmp_path)
    f = root / "mcap" / "episode_000001.mcap"
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    f.write_bytes(bytes(raw))
    problems = validate_dataset(root)
    assert problems and any("episode_000001.mcap" in p for p in problems)


def test_convert_in_place_and_to_new_dataset(tmp_path: Path) -> None:
    root = make(tmp_path, formats=("mcap",))
    assert Dataset(root).formats == ["mcap"] and not (root / "lerobot").exists()
    r = runner.invoke(app, ["dataset", "convert", str(root), "--to", "lerobot"])
    assert r.exit_code == 0, r.output
    ds = Dataset(root)
    assert ds.formats == ["mcap", "lerobot"]
    assert validate_dataset(root) == []
    r = runner.invoke(app, ["dataset", "convert", str(root), "--to", "lerobot"])
    assert r.exit_code == 1 and "already has a lerobot copy" in r.output
    only = tmp_path / "only-mcap"
    r = runner.invoke(app, ["dataset", "convert", str(root), "--to", "mcap", "--out", str(only)])
    assert r.exit_code == 0, r.output
    assert Dataset(only).formats == ["mcap"] and Dataset(only).content_hash == ds.content_hash
    lr = make(tmp_path, name="lr", formats=("lerobot",))
    assert not (lr / "mcap").exists()
    r = runner.invoke(app, ["dataset", "convert", str(lr), "--to", "mcap"])
    assert r.exit_code == 0, r.output
    assert validate_dataset(lr) == []


def test_cli_info_and_validate(tmp_path: Path) -> None:
    root = make(tmp_path, layout=QUADRUPED, n=2, length=80, quality={"falls": 0, "vx_rmse": 0.01})
    r = runner.invoke(app, ["dataset", "info", str(root)])
    assert r.exit_code == 0, r.output
    for text in ("a1", "episodes", "/joint_states", "joint_pos", "content hash", "vx_rmse", "400 Hz"):
        assert text in r.output
    r = runner.invoke(app, ["dataset", "validate", str(root)])
    assert r.exit_code == 0 and "valid" in r.output
    shutil.rmtree(root / "lerobot" / "meta" / "episodes")
    r = runner.invoke(app, ["dataset", "validate", str(root)])
    assert r.exit_code == 1 and "problem:" in r.output


def test_cli_bad_paths_are_one_line(tmp_path: Path) -> None:
    for args in (["dataset", "info", str(tmp_path / "nope")], ["dataset", "validate", str(tmp_path)]):
        r = runner.invoke(app, args)
        assert r.exit_code != 0
        assert "Traceback" not in r.output
        lines = [line for line in r.output.splitlines() if line.strip()]
        assert any("error:" in line or "problem:" in line for line in lines)


def test_manifest_records_quality_and_episode_meta(tmp_path: Path) -> None:
    eps = [random_episode(ARM, 20, seed=i) for i in range(2)]
    eps[1].meta = {"success": True, "final_error_m": 0.004}
    root = write_dataset(tmp_path / "m", ARM, eps, generator=GEN, quality={"success_rate": 1.0}, **META)
    ds = Dataset(root)
    assert ds.manifest["quality"] == {"success_rate": 1.0}
    assert ds.episode_meta(1)["meta"]["final_error_m"] == 0.004
    assert next(iter(ds.episodes()))  # readable
    assert np.array_equal(ds.episode(1).data["joint_pos"], eps[1].data["joint_pos"])
