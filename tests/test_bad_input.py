"""Bad input through the command line: one clear line, a non-zero exit, nothing half-written."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer
from oscdata.cli.main import app
from typer.testing import CliRunner

from oscdata.errors import DataError
from oscdata.io.dataset import write_dataset
from oscdata.io.mcap import latent_topic, write_episode
from oscdata.layout import ARM, QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode

runner = CliRunner()
A1_MAP = str(files("oscdata._schemas").joinpath("mappings/a1.toml"))
META = {"generator": {"name": "test", "config": {}}, "seeds": {"dataset": 0},
        "robot_model": {"file": "none", "sha256": None}}


def _one_line_error(result, *needles: str) -> None:
    assert result.exit_code != 0
    assert "Traceback" not in result.output
    text = " ".join(result.output.split())
    for n in needles:
        assert n in text, (n, result.output)


def _dataset(tmp: Path, layout=QUADRUPED) -> Path:
    return write_dataset(tmp / "ds", layout, [random_episode(layout, 300, seed=i) for i in range(2)], **META)


def test_truncated_mcap_in_dataset(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    f = root / "mcap" / "episode_000001.mcap"
    raw = f.read_bytes()
    f.write_bytes(raw[: len(raw) * 2 // 3])
    r = runner.invoke(app, ["dataset", "validate", str(root)])
    _one_line_error(r, "episode_000001.mcap")
    assert all(line.startswith(("problem:", "validating")) or not line.strip() or line.startswith(" ")
               for line in r.output.splitlines())


def test_damaged_mcap_in_dataset_convert_and_train(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    f = root / "mcap" / "episode_000001.mcap"
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 2] ^= 0x10  # inside the compressed records of the only chunk
    f.write_bytes(bytes(raw))
    out = tmp_path / "copy"
    for args in (["dataset", "convert", str(root), "--to", "lerobot", "--out", str(out)],
                 ["train", str(root), "--epochs", "1", "--out", str(tmp_path / "models")]):
        r = runner.invoke(app, args)
        _one_line_error(r, "episode_000001.mcap: damaged chunk record (opcode 0x06) at byte")
        assert len([line for line in r.stderr.splitlines() if line.startswith("error:")]) == 1, r.stderr
    assert not out.exists() and not (tmp_path / ".copy.partial").exists()


def test_truncated_mcap_import_recovers_or_says_where(tmp_path: Path) -> None:
    f = tmp_path / "run.mcap"
    write_episode(f, random_episode(QUADRUPED, 4000, seed=1))
    raw = f.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(raw[:40])
    r = runner.invoke(app, ["import", "rosbag", str(tmp_path / "cut.mcap"), "--mapping", A1_MAP,
                            "--out", str(tmp_path / "out")])
    _one_line_error(r, "cut.mcap")
    assert not (tmp_path / "out").exists()


def test_non_ros2_profile(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    f = root / "mcap" / "episode_000000.mcap"
    with open(f, "wb") as fh:
        w = Writer(fh)
        w.start(profile="x-json", library="test")
        sid = w.register_schema("Point", "jsonschema", b"{}")
        cid = w.register_channel("/joint_states", "json", sid)
        w.add_message(cid, log_time=0, data=b"{}", publish_time=0)
        w.finish()
    r = runner.invoke(app, ["dataset", "validate", str(root)])
    _one_line_error(r, "episode_000000.mcap", "ros2")


def test_schema_that_does_not_match_layout(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    write_episode(root / "mcap" / "episode_000000.mcap", random_episode(ARM, 300, seed=0))
    r = runner.invoke(app, ["dataset", "validate", str(root)])
    _one_line_error(r, "episode_000000.mcap")


def test_nan_handed_to_the_writer_writes_nothing(tmp_path: Path) -> None:
    ep = random_episode(QUADRUPED, 200, seed=2)
    T, D = len(ep), 8
    mu = np.zeros((T, D), np.float32)
    mu[50, 3] = np.nan
    with pytest.raises(DataError, match="NaN|inf|finite"):
        extra = latent_topic(mu, mu * 0, mu * 0, np.array([0], np.uint32), np.zeros((T, 1), np.float32),
                             np.zeros(T), np.zeros(T, np.uint32), ep.stamps_ns())
        write_episode(tmp_path / "run.mcap", ep, extra=[extra])
    assert not list(tmp_path.iterdir())
    bad = dict(ep.data)
    bad["base_pos"] = bad["base_pos"].copy()
    bad["base_pos"][7, 0] = np.inf
    with pytest.raises(DataError, match="base_pos: NaN or inf at tick 7"):
        write_dataset(tmp_path / "ds", QUADRUPED, [Episode(QUADRUPED, bad)], **META)
    assert not (tmp_path / "ds").exists()


def test_manifest_hash_mismatch_cli(tmp_path: Path) -> None:
    root = _dataset(tmp_path, ARM)
    m = json.loads((root / "manifest.json").read_text())
    m["content_hash"] = "sha256:" + "1" * 64
    (root / "manifest.json").write_text(json.dumps(m))
    _one_line_error(runner.invoke(app, ["dataset", "validate", str(root)]), "content hash", "does not match")


def test_not_a_dataset_and_wrong_arguments(tmp_path: Path) -> None:
    _one_line_error(runner.invoke(app, ["dataset", "info", str(tmp_path)]), "not a dataset")
    _one_line_error(runner.invoke(app, ["windows", "build", str(tmp_path), "--spec", "trot", "--out",
                                        str(tmp_path / "w")]), "not a dataset")
    root = _dataset(tmp_path, ARM)
    _one_line_error(runner.invoke(app, ["windows", "build", str(root), "--spec", "walk", "--out",
                                        str(tmp_path / "w")]), "unknown window preset")
    _one_line_error(runner.invoke(app, ["windows", "build", str(root), "--spec", "trot", "--out",
                                        str(tmp_path / "w")]), "robot a1", "panda")
    _one_line_error(runner.invoke(app, ["dataset", "convert", str(root), "--to", "hdf5"]), "unknown format")
    _one_line_error(runner.invoke(app, ["generate", "trot", "--minutes", "0", "--out", str(tmp_path / "t")]),
                    "positive")
    assert not (tmp_path / "t").exists()
