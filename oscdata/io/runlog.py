"""Run logs of deployments: ``RUNDIR/run.mcap`` (robot topics + ``/latent``), ``metrics.json``, ``run.json``;
sets of runs (one directory per goal and a summary ``metrics.json``); replay directories."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import OscError
from ..layout import Episode, Layout
from .atomic import atomic_dir, json_text, write_json_atomic
from .mcap import LATENT_TOPIC, McapFile, latent_topic, read_columns, read_episode, write_episode

RUN_MCAP = "run.mcap"
METRICS = "metrics.json"
RUN_INFO = "run.json"
#: A replay directory: the log's topics with the replayed ``/latent``, the latent table, the replay record.
REPLAY_MCAP = "replay.mcap"
LATENT_TABLE = "latent.parquet"
REPLAY_INFO = "replay.json"


@dataclass
class LatentLog:
    """Per-planning-step latent state: ``mu``, ``log_var``, ``z`` (z as decoded, drive dims overwritten)
    of shape (T, D); ``drive_dims`` (K,); ``drive_value`` (T, K); ``phase``, ``stance_counter`` (T,);
    ``stamps_ns`` (T,) the tick (from the run start) of the window each latent encodes."""

    mu: np.ndarray
    log_var: np.ndarray
    z: np.ndarray
    drive_dims: np.ndarray
    drive_value: np.ndarray
    phase: np.ndarray
    stance_counter: np.ndarray
    stamps_ns: np.ndarray

    def __len__(self) -> int:
        return len(self.stamps_ns)

    def columns(self) -> dict[str, np.ndarray]:
        """The log as named arrays, as :func:`read_run` returns a logged ``/latent`` (``stamp`` in ns)."""
        return {"mu": self.mu, "log_var": self.log_var, "z": self.z, "drive_value": self.drive_value,
                "phase": self.phase, "stance_counter": self.stance_counter, "stamp": self.stamps_ns}


class RunRecord(TypedDict, total=False):
    """``run.json`` of a run directory: what ran, with which model and settings, and how long it took.

    Walking runs name the model by ``model_id``/``model_path`` and the controller as a string;
    reach runs by a ``model`` object and the servo as a ``controller`` object.
    """

    format: str
    kind: str
    controller: str | dict[str, Any]
    model_id: str
    model_path: str
    model: dict[str, Any]
    drive: dict[str, Any]
    drive_analysed_now: bool
    config: dict[str, Any]
    seed: int
    latent_start_tick: int
    warmup: dict[str, Any]
    initial_drive_phase: float
    gait_phase: str
    gait_lock: dict[str, Any] | None
    latent_stamp: str
    ticks: int
    wall_s: float
    real_time_factor: float | None
    package_version: str
    decoder_action: dict[str, Any]
    z_start: dict[str, Any]
    z_goal: dict[str, Any]
    q_goal_ik: list[float]
    decoded_joint_pos: list[list[float]]
    commanded_joint_pos: list[list[float]]
    velocity_limits_rad_s: list[float]


def write_run(rundir: str | Path, episode: Episode, latent: LatentLog | None, metrics: dict[str, Any],
              info: RunRecord, *, overwrite: bool = True) -> Path:
    """Write a run directory atomically (built under ``.<name>.partial``, then renamed)."""
    extra = []
    if latent is not None and len(latent):
        extra.append(latent_topic(latent.mu, latent.log_var, latent.z, latent.drive_dims, latent.drive_value,
                                  latent.phase, latent.stance_counter, latent.stamps_ns))
    with atomic_dir(rundir, overwrite=overwrite) as tmp:
        write_episode(tmp / RUN_MCAP, episode, extra=extra)
        (tmp / METRICS).write_text(json_text(metrics))
        (tmp / RUN_INFO).write_text(json_text(info))
    return Path(rundir)


def write_replay(out: str | Path, episode: Episode, mu: np.ndarray, log_var: np.ndarray, stamps_ns: np.ndarray,
                 table: pa.Table, info: dict[str, Any], *, overwrite: bool = True) -> Path:
    """Write a replay directory atomically: ``replay.mcap`` (the episode's topics and ``/latent`` with μ as z,
    no drive), ``latent.parquet`` (``table``) and ``replay.json`` (``info``)."""
    n = len(mu)
    topic = latent_topic(mu, log_var, mu, np.zeros(0, dtype=np.uint32), np.zeros((n, 0), dtype=np.float32),
                         np.zeros(n), np.zeros(n, dtype=np.uint32), stamps_ns)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        write_episode(tmp / REPLAY_MCAP, episode, extra=[topic])
        pq.write_table(table, tmp / LATENT_TABLE)
        (tmp / REPLAY_INFO).write_text(json_text(info))
    return Path(out)


def write_run_set_summary(directory: str | Path, summary: dict[str, Any]) -> Path:
    """Write the summary ``metrics.json`` of a set of runs (one run directory per goal inside ``directory``)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    write_json_atomic(directory / METRICS, summary)
    return directory / METRICS


def run_mcap(path: str | Path) -> Path:
    """The MCAP file of a run directory, or ``path`` itself if it is an MCAP file."""
    path = Path(path)
    if path.is_dir():
        if not (path / RUN_MCAP).is_file():
            raise OscError(f"{path}: not a run directory (no {RUN_MCAP})")
        return path / RUN_MCAP
    if not path.is_file():
        raise OscError(f"{path}: no such file or directory")
    return path


def read_run(path: str | Path, layout: Layout) -> tuple[Episode, dict[str, np.ndarray] | None]:
    """The robot episode of a run log and its ``/latent`` columns (None if it has none)."""
    f = run_mcap(path)
    episode = read_episode(f, layout)
    cols = read_columns(f, [LATENT_TOPIC]) if _has_topic(f, LATENT_TOPIC) else {}
    return episode, (dict(cols[LATENT_TOPIC]) if LATENT_TOPIC in cols else None)


def is_run_dir(path: str | Path) -> bool:
    """Whether ``path`` is a run directory (``run.mcap`` and ``run.json``)."""
    path = Path(path)
    return (path / RUN_MCAP).is_file() and (path / RUN_INFO).is_file()


@dataclass
class RunSummary:
    """What a run directory holds: its ``run.json``, ``metrics.json`` and the topics of ``run.mcap``
    as ``(topic, message type, message count)``, with the log's time span in seconds."""

    path: Path
    info: dict[str, Any]
    metrics: dict[str, Any]
    topics: list[tuple[str, str, int]]
    duration_s: float

    @property
    def controller(self) -> str:
        """What drove the robot: the walking run's controller name, or the reach run's kind and servo."""
        c = self.info.get("controller")
        if isinstance(c, dict):
            return f"latent {self.info.get('kind', 'run')}: {c.get('type', 'servo')} at {c.get('rate_hz', '?')} Hz"
        return str(c) if c is not None else "?"

    @property
    def model(self) -> tuple[str, str]:
        """(model id, model path) of the deployed model."""
        m = self.info.get("model")
        if isinstance(m, dict):
            return str(m.get("id", "?")), str(m.get("path", ""))
        return str(self.info.get("model_id", "?")), str(self.info.get("model_path", ""))


def sub_runs(path: str | Path) -> list[Path]:
    """The run directories directly inside ``path`` (a multi-goal deployment writes one per goal)."""
    path = Path(path)
    return sorted(c for c in path.iterdir() if c.is_dir() and is_run_dir(c)) if path.is_dir() else []


def summarise_runs(path: str | Path) -> tuple[dict[str, Any], list[RunSummary]]:
    """A multi-goal deployment directory: its summary ``metrics.json`` (empty without one) and the
    :class:`RunSummary` of every run directory in it."""
    path = Path(path)
    runs = sub_runs(path)
    if not runs:
        raise OscError(f"{path}: holds no run directories")
    summary = _read_json(path / METRICS, path) if (path / METRICS).is_file() else {}
    return summary, [summarise_run(r) for r in runs]


def _read_json(file: Path, where: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(file.read_text()))
    except json.JSONDecodeError as exc:
        raise OscError(f"{where}: unreadable {file.name}: {exc}") from None


def summarise_run(path: str | Path) -> RunSummary:
    """The :class:`RunSummary` of a run directory (one clear error if it is not one)."""
    path = Path(path)
    if not is_run_dir(path):
        raise OscError(f"{path}: not a run directory (needs {RUN_MCAP} and {RUN_INFO})")
    info = _read_json(path / RUN_INFO, path)
    metrics = _read_json(path / METRICS, path) if (path / METRICS).is_file() else {}
    with McapFile(path / RUN_MCAP) as f:
        stats = f.statistics
        counts = dict(stats.channel_message_counts) if stats is not None else {}
        topics = sorted((c.topic, f.msgtype(c), int(counts.get(cid, 0))) for cid, c in f.channels.items())
        span = (stats.message_end_time - stats.message_start_time) / 1e9 if stats and stats.message_count else 0.0
    return RunSummary(path, info, metrics, topics, span)


def _has_topic(path: Path, topic: str) -> bool:
    with McapFile(path) as f:
        return f.channel_for(topic) is not None
