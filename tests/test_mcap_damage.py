"""Damaged MCAP files never crash anything: a property test over real episode files of both robots.

Each example damages one MCAP file of a small dataset — truncates it, flips a bit, overwrites,
duplicates or zeroes a span, near a record boundary (where the structure is) or anywhere — and
then reads, checks, validates, converts and imports it. Every step either gives the original
data (or, where the reader says it recovered a truncated file, a prefix of it) or raises
:class:`~oscdata.errors.OscError`; the command line answers with problem lines or one error
line, never a traceback, and leaves no converted copy behind when it fails. A file the
integrity check passes reads back exactly.
"""

from __future__ import annotations

import shutil
import struct
import tempfile
import warnings
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oscdata.cli.dataset import app as dataset_app
from typer.testing import CliRunner

from oscdata.errors import OscError
from oscdata.io.dataset import Dataset, write_dataset
from oscdata.io.mcap import McapRecoveryWarning, check_mcap, read_columns, read_episode, write_episode
from oscdata.io.rosbag_import import import_rosbag, load_mapping
from oscdata.layout import ARM, QUADRUPED, Episode, Layout
from oscdata.layout.synthetic import random_episode

EXAMPLES = 150  # per robot: a few hundred damaged files in all
CHUNK_SIZE = 16384  # several chunks, each with its message indexes, in a small file
EPISODE = "mcap/episode_000000.mcap"
ROBOTS = {"a1": (QUADRUPED, 40), "panda": (ARM, 100)}
META = {"generator": {"name": "test", "config": {}}, "seeds": {"dataset": 0},
        "robot_model": {"file": "none", "sha256": None}}
runner = CliRunner()


@dataclass
class Original:
    """An intact dataset and what each way of reading its MCAP file gives."""

    layout: Layout
    episode: Episode
    root: Path
    data: bytes
    boundaries: list[int]  # where every top-level record starts, and the footer's magic
    columns: dict
    mapping: object
    imported: Episode


def _record_starts(data: bytes) -> list[int]:
    """Offsets of the top-level records (read independently of the code under test) and of the closing magic."""
    starts, pos = [], 8
    while pos + 9 <= len(data) - 8:
        starts.append(pos)
        pos += 9 + struct.unpack_from("<Q", data, pos + 1)[0]
    return [*starts, len(data) - 8]


def _original(base: Path, robot: str) -> Original:
    layout, ticks = ROBOTS[robot]
    episode = random_episode(layout, ticks, seed=7)
    root = write_dataset(base / robot, layout, [episode], formats=("mcap",), **META)
    write_episode(root / EPISODE, episode, chunk_size=CHUNK_SIZE)  # same content hash, more structure
    path = root / EPISODE
    mapping = load_mapping(files("oscdata._schemas").joinpath(f"mappings/{robot}.toml"))
    return Original(layout, episode, root, path.read_bytes(), _record_starts(path.read_bytes()), read_columns(path),
                    mapping, import_rosbag([path], mapping))


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Original]:
    base = tmp_path_factory.mktemp("damage")
    return {robot: _original(base, robot) for robot in ROBOTS}


@st.composite
def damage(draw: st.DrawFn, size: int, boundaries: list[int]) -> tuple[str, int, int, int]:
    """(kind, position, length, value): one truncation, bit flip, overwrite, duplication or zeroed span."""
    kind = draw(st.sampled_from(("truncate", "flip", "overwrite", "duplicate", "zero")))
    if draw(st.booleans()):
        pos = draw(st.sampled_from(boundaries)) + draw(st.integers(0, 48))
    else:
        pos = draw(st.integers(0, size - 1))
    return kind, min(pos, size - 1), draw(st.integers(1, 64)), draw(st.integers(0, 255))


def _damaged(data: bytes, kind: str, pos: int, length: int, value: int) -> bytes:
    if kind == "truncate":
        return data[:pos]
    if kind == "flip":
        return data[:pos] + bytes([data[pos] ^ (1 << value % 8)]) + data[pos + 1:]
    if kind == "overwrite":
        span = bytes((value + 31 * i) % 256 for i in range(length))
        return (data[:pos] + span + data[pos + length:])[:len(data)]
    if kind == "duplicate":
        return data[:pos + length] + data[pos:]
    return data[:pos] + bytes(min(length, len(data) - pos)) + data[pos + length:]


def _attempt(fn):
    """``("ok", value, recovered)`` or ``("error", exc)``; anything but an OscError propagates and fails the test."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            value = fn()
        except OscError as exc:
            return "error", exc, False
    return "ok", value, any(issubclass(w.category, McapRecoveryWarning) for w in caught)


def _columns_equal(got: dict, want: dict, prefix: bool) -> bool:
    if list(got) != list(want):
        return False
    for topic, cols in want.items():
        n = got[topic].messages if prefix else cols.messages
        if got[topic].messages != n or list(got[topic]) != list(cols):
            return False
        if not all(np.array_equal(got[topic][k], v[:n]) for k, v in cols.items()):
            return False
    return True


def _check_reads(o: Original, path: Path) -> None:
    problems = check_mcap(path)
    assert all(isinstance(p, str) and "\n" not in p for p in problems)
    outcome, columns, recovered = _attempt(lambda: read_columns(path))
    if outcome == "ok":
        assert _columns_equal(columns, o.columns, prefix=recovered)
    if not problems:  # a file the check passes reads back exactly
        assert outcome == "ok" and not recovered and _columns_equal(columns, o.columns, prefix=False)
    outcome, episode, recovered = _attempt(lambda: read_episode(path, o.layout))
    if outcome == "ok":
        want = o.episode.slice(0, len(episode)) if recovered else o.episode
        assert episode.equals(want)
    if not problems:
        assert outcome == "ok" and not recovered and episode.equals(o.episode)
    outcome, imported, _ = _attempt(lambda: import_rosbag([path], o.mapping))
    if outcome == "ok":
        assert imported.equals(o.imported)


def _check_cli(o: Original, root: Path, work: Path) -> None:
    result = runner.invoke(dataset_app, ["validate", str(root)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    if result.exit_code == 0:
        assert [ep.equals(o.episode) for ep in Dataset(root).episodes()] == [True]
    else:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert lines and all(line.startswith(("problem:", "error:")) for line in lines), result.stderr
    out = work / "converted"
    result = runner.invoke(dataset_app, ["convert", str(root), "--to", "lerobot", "--out", str(out)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    if result.exit_code == 0:
        assert [ep.equals(o.episode) for ep in Dataset(out).episodes("lerobot")] == [True]
    else:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:"), result.stderr
        assert sorted(p.name for p in work.iterdir()) == ["ds"]  # no copy, not even a partial one


def _exercise(o: Original, data: bytes) -> None:
    with tempfile.TemporaryDirectory(prefix="oscdata-damage-") as tmp:
        work = Path(tmp)
        root = work / "ds"
        shutil.copytree(o.root, root)
        (root / EPISODE).write_bytes(data)
        _check_reads(o, root / EPISODE)
        _check_cli(o, root, work)


@pytest.mark.parametrize("robot", ROBOTS)
def test_damaged_mcap_gives_the_original_data_or_one_error(originals: dict[str, Original], robot: str) -> None:
    o = originals[robot]

    @settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(damage(len(o.data), o.boundaries))
    def check(d: tuple[str, int, int, int]) -> None:
        _exercise(o, _damaged(o.data, *d))

    check()


def test_the_intact_file_passes_every_step(originals: dict[str, Original]) -> None:
    for o in originals.values():
        assert check_mcap(o.root / EPISODE) == [] and len(o.boundaries) > 20
        _exercise(o, o.data)
