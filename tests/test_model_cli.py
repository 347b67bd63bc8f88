"""``osc train`` and ``osc models``: a run end to end, SIGINT and --resume, bad input as one line."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import typer
from oscdata.cli import common
from oscdata.cli import models as models_cli
from oscdata.cli import train as train_cli
from typer.testing import CliRunner

from oscdata.io.dataset import Dataset, write_dataset
from oscdata.layout import ARM, QUADRUPED
from oscdata.layout.synthetic import random_episode
from oscdata.model import model_id, preset
from oscdata.model.registry import list_models

app = typer.Typer()
app.command("train")(train_cli.train)
app.add_typer(models_cli.app, name="models")
runner = CliRunner()

FAST = ["--epochs", "2", "--samples-per-epoch", "128", "--batch-size", "64", "--threads", "1"]


@pytest.fixture(scope="module", autouse=True)
def wide_console() -> Iterator[None]:
    """Tables rendered 200 columns wide, whatever terminal or ``COLUMNS`` the test process inherited (rich
    reads both, and a narrow one wraps the cells the tests look for)."""
    with pytest.MonkeyPatch.context() as mp:
        for c in (common.console, common.err_console):
            mp.setattr(c, "_width", 200)
        yield


def _dataset(root: Path, layout=QUADRUPED, n: int = 3, length: int = 300) -> Path:
    eps = [random_episode(layout, length, seed=i) for i in range(n)]
    return write_dataset(root, layout, eps, generator={"name": "synthetic", "config": {}}, seeds={"dataset": 0},
                         robot_model={"file": "x", "sha256": None})


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("cli")
    ds = _dataset(tmp / "trot-ds")
    out = tmp / "models"
    for seed in ("0", "1"):
        r = runner.invoke(app, ["train", str(ds), "--preset", "trot", "--seed", seed, "--out", str(out), *FAST])
        assert r.exit_code == 0, r.output
        assert "trained" in r.output and "joint_angle_nmse" in r.output
    return ds, out


def test_train_list_show_diff_publish(trained: tuple[Path, Path], tmp_path: Path) -> None:
    ds, out = trained
    entries = list_models(out)
    assert len(entries) == 2 and {e.name for e in entries} == {"trot"}
    a, b = sorted(entries, key=lambda e: e.training["seed"])
    assert (out / ".windows").is_dir()  # the window store is cached beside the models, built once
    assert len(list((out / ".windows").iterdir())) == 1
    r = runner.invoke(app, ["train", str(ds), "--seed", "0", "--out", str(out), *FAST])
    assert r.exit_code == 0 and "already trained" in r.output
    r = runner.invoke(app, ["models", "list", "--root", str(out)])
    assert r.exit_code == 0 and a.model_id in r.output and b.model_id in r.output
    r = runner.invoke(app, ["models", "show", a.model_id[:5], "--root", str(out)])
    assert r.exit_code == 0, r.output
    assert "N=50 r=4 M=10 J=11" in r.output and "not yet analysed" in r.output
    r = runner.invoke(app, ["models", "diff", a.model_id, b.model_id, "--root", str(out)])
    assert r.exit_code == 0 and "training.seed" in r.output
    r = runner.invoke(app, ["models", "publish", a.model_id, "--repo-id", "me/trot", "--dry-run", "--root", str(out)])
    assert r.exit_code == 0 and "model.safetensors" in r.output and "dry run" in r.output
    dest = tmp_path / "hub-layout"
    r = runner.invoke(app, ["models", "publish", a.model_id, "--repo-id", "me/trot", "--to", str(dest),
                            "--root", str(out)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in dest.iterdir()) == ["README.md", "config.json", "metrics.parquet",
                                                      "model.safetensors", "training.json"]


def _one_error_line(output: str) -> str:
    assert "Traceback" not in output
    lines = [ln for ln in output.splitlines() if ln.strip()]
    assert len(lines) == 1, output
    return lines[0]


def test_bad_input_is_one_clear_line(trained: tuple[Path, Path], tmp_path: Path) -> None:
    ds, out = trained
    r = runner.invoke(app, ["train", str(tmp_path), "--out", str(tmp_path / "m")])
    assert r.exit_code == 1 and "not a dataset" in _one_error_line(r.output)
    r = runner.invoke(app, ["train", str(ds), "--preset", "reach", "--out", str(tmp_path / "m")])
    assert r.exit_code == 1 and "preset reach is for the panda robot" in _one_error_line(r.output)
    arm = _dataset(tmp_path / "arm-ds", ARM, n=2, length=20)
    r = runner.invoke(app, ["train", str(arm), "--preset", "trot", "--out", str(tmp_path / "m")])
    assert r.exit_code == 1 and "preset trot is for the a1 robot" in _one_error_line(r.output)
    r = runner.invoke(app, ["train", str(ds), "--preset", "gallop", "--out", str(tmp_path / "m")])
    assert r.exit_code == 1 and "unknown model preset" in _one_error_line(r.output)
    r = runner.invoke(app, ["models", "show", "abcdef123456", "--root", str(out)])
    assert r.exit_code == 1 and "unknown model id" in _one_error_line(r.output)
    r = runner.invoke(app, ["models", "diff", "abcdef", "0000", "--root", str(out)])
    assert r.exit_code == 1 and "unknown model id" in _one_error_line(r.output)


def test_sigint_exits_cleanly_and_resume_finishes_with_the_same_weights(trained: tuple[Path, Path],
                                                                        tmp_path: Path) -> None:
    ds, out = trained
    args = ["--preset", "trot", "--seed", "0", "--epochs", "3", "--samples-per-epoch", "2048", "--batch-size", "16",
            "--threads", "1", "--windows-cache", str(out / ".windows")]
    cmd = [sys.executable, "-m", "oscdata.cli.train", str(ds), "--out", str(tmp_path / "m"), *args]
    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    recipe = preset("trot").with_overrides(epochs=3, samples_per_epoch=2048, batch_size=16, threads=1)
    mid = model_id(Dataset(ds).content_hash, recipe, 0)
    state = tmp_path / "m" / "trot" / f".{mid}.partial" / "checkpoint" / "state.json"
    deadline = time.monotonic() + 120
    while not state.is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert state.is_file(), "no checkpoint appeared"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    message = [ln for ln in err.splitlines() if "--resume" in ln]
    assert len(message) == 1 and "checkpoint saved" in message[0]
    r = runner.invoke(app, ["train", str(ds), "--out", str(tmp_path / "m"), *args])
    assert r.exit_code == 1 and "pass --resume" in r.output
    r = runner.invoke(app, ["train", str(ds), "--out", str(tmp_path / "m"), "--resume", *args])
    assert r.exit_code == 0 and "resuming" in r.output, r.output
    r = runner.invoke(app, ["train", str(ds), "--out", str(tmp_path / "straight"), *args])
    assert r.exit_code == 0, r.output

    def digest(root: Path) -> str:
        return hashlib.sha256((root / "trot" / mid / "model.safetensors").read_bytes()).hexdigest()

    assert digest(tmp_path / "m") == digest(tmp_path / "straight")
    assert json.loads((tmp_path / "m" / "trot" / mid / "training.json").read_text())["sessions"] == 2


@pytest.mark.filterwarnings("ignore:.*truncated or damaged MCAP")
def test_a_failed_train_leaves_no_partial_window_store(tmp_path: Path) -> None:
    ds = _dataset(tmp_path / "ds")
    manifest = json.loads((ds / "manifest.json").read_text())
    damaged = ds / manifest["episodes"][1]["mcap"]  # the store build has copied episode 0 when it reads this
    damaged.write_bytes(damaged.read_bytes()[: damaged.stat().st_size // 2])
    out = tmp_path / "models"
    r = runner.invoke(app, ["train", str(ds), "--preset", "trot", "--out", str(out), *FAST])
    assert r.exit_code == 1 and "Traceback" not in r.output
    last = " ".join(r.output.split()).rsplit("error: ", 1)[-1]
    assert "episode_000001.mcap" in last and "damaged" in last
    cache = out / ".windows"
    assert cache.is_dir() and list(cache.iterdir()) == []  # no store, complete or partial
    assert not list(out.glob("trot/*")) and not list(out.glob("trot/.*"))  # training never started
