"""Replay logged runs through a model's encoder: latent trajectories of deployments, datasets and imports.

A log is read into a layout episode (a run directory or any of our MCAP files directly; any other
rosbag2, ROS 1 or MCAP recording through an import mapping), every tick where a full Eq. 1
window fits is encoded (μ, log σ²) with the same :class:`~oscdata.windows.WindowFeaturizer` a live
loop uses, and the result is written as ``RUNDIR/replay.mcap`` (the log's robot topics plus
``/latent``, stamped with each window's anchor tick), ``RUNDIR/latent.parquet`` (tick, stamp,
``mu_i``, ``log_var_i``) and ``RUNDIR/replay.json``. When the log carries a ``/latent`` of its own
(a deployment), the replayed μ and log σ² are compared with it at the same stamps.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import torch

from .. import __version__
from ..errors import OscError
from ..io.atomic import atomic_dir, json_text
from ..io.mcap import latent_topic, write_episode
from ..io.rosbag_import import import_rosbag, load_mapping
from ..layout import Episode
from ..model import LoadedModel, load
from ..windows import WindowFeaturizer
from .encoding import encode_rows
from .runlog import read_run, run_mcap

REPLAY_MCAP = "replay.mcap"
LATENT_TABLE = "latent.parquet"
REPLAY_INFO = "replay.json"


@dataclass
class Replay:
    """Latents of every full window of a log: ``ticks`` (anchor ticks), ``stamps_ns``, ``mu``, ``log_var``."""

    episode: Episode
    ticks: np.ndarray
    stamps_ns: np.ndarray
    mu: np.ndarray
    log_var: np.ndarray
    logged: dict[str, np.ndarray] | None
    comparison: dict[str, Any] | None
    exact: bool

    def table(self) -> pa.Table:
        """The latent table: ``tick``, ``stamp_ns``, ``mu_i``, ``log_var_i``."""
        cols: dict[str, pa.Array] = {"tick": pa.array(self.ticks, pa.int64()),
                                     "stamp_ns": pa.array(self.stamps_ns, pa.int64())}
        for i in range(self.mu.shape[1]):
            cols[f"mu_{i}"] = pa.array(self.mu[:, i], pa.float32())
        for i in range(self.log_var.shape[1]):
            cols[f"log_var_{i}"] = pa.array(self.log_var[:, i], pa.float32())
        return pa.table(cols)


def read_log(path: str | Path, loaded: LoadedModel, mapping: str | Path | None = None
             ) -> tuple[Episode, dict[str, np.ndarray] | None]:
    """The episode of a log for ``loaded``'s robot and its logged ``/latent`` columns (if any).

    With ``mapping``, ``path`` is imported as a rosbag2 directory, ROS 1 bag or MCAP recording.
    """
    layout = loaded.spec.layout
    if mapping is not None:
        mp = load_mapping(mapping)
        if mp.layout.robot != layout.robot:
            raise OscError(f"mapping {mapping} is for the {mp.layout.robot}, the model for the {layout.robot}")
        return import_rosbag([Path(path)], mp), None
    return read_run(run_mcap(path), layout)


def compare_latents(ticks: np.ndarray, mu: np.ndarray, log_var: np.ndarray, logged: dict[str, np.ndarray],
                    period_ns: int) -> dict[str, Any]:
    """Max absolute differences between replayed and logged μ and log σ² at the logged stamps."""
    stamps = np.asarray(logged["stamp"], dtype=np.int64)
    if len(stamps) == 0:
        return {"compared": 0, "missing": 0, "max_abs_mu": None, "max_abs_log_var": None}
    t = stamps // period_ns
    pos = np.searchsorted(ticks, t)
    ok = (pos < len(ticks)) & (stamps % period_ns == 0)
    ok[ok] = ticks[pos[ok]] == t[ok]
    lmu = np.asarray(logged["mu"], dtype=np.float64)[ok]
    llv = np.asarray(logged["log_var"], dtype=np.float64)[ok]
    if lmu.shape[1:] != mu.shape[1:]:
        raise OscError(f"the log's latents have {lmu.shape[1]} dimensions, the model's {mu.shape[1]}")
    dmu = np.abs(mu[pos[ok]].astype(np.float64) - lmu)
    dlv = np.abs(log_var[pos[ok]].astype(np.float64) - llv)
    return {"compared": int(ok.sum()), "missing": int((~ok).sum()),
            "max_abs_mu": float(dmu.max()) if len(dmu) else None,
            "max_abs_log_var": float(dlv.max()) if len(dlv) else None}


def replay_episode(episode: Episode, loaded: LoadedModel, *, logged: dict[str, np.ndarray] | None = None,
                   exact: bool | None = None, batch: int = 4096,
                   progress: Callable[[int], None] | None = None) -> Replay:
    """Encode every full window of ``episode`` (anchors r(N−1) … T−1, one per tick).

    ``exact`` encodes one window at a time on one thread, as a live loop does, so a deployment's
    logged latents are reproduced bit for bit (batched matrix products round differently, by a
    few float32 units in the last place); by default it is on when ``logged`` latents are given.
    """
    spec = loaded.spec
    if episode.layout.robot != spec.robot:
        raise OscError(f"the log holds {episode.layout.robot} data, the model is for the {spec.robot}")
    fz = WindowFeaturizer(spec)
    rows = fz.rows(episode)
    ticks = np.arange(spec.past_ticks, len(rows), dtype=np.int64)
    if len(ticks) == 0:
        raise OscError(f"the log has {len(rows)} ticks, fewer than one window needs ({spec.past_ticks + 1})")
    exact = logged is not None if exact is None else exact
    threads = torch.get_num_threads()
    if exact:
        torch.set_num_threads(1)
    try:
        mu, log_var = encode_rows(loaded, fz, rows, ticks, batch=batch, encode_batch=1 if exact else None,
                                  progress=progress)
    finally:
        torch.set_num_threads(threads)
    period = episode.layout.period_ns
    comparison = compare_latents(ticks, mu, log_var, logged, period) if logged is not None else None
    return Replay(episode, ticks, ticks * period, mu, log_var, logged, comparison, exact)


def replay(log: str | Path, model: str | Path, out: str | Path, *, root: str | Path = "models",
           mapping: str | Path | None = None, exact: bool | None = None,
           progress: Callable[[int], None] | None = None, overwrite: bool = True) -> tuple[Replay, Path]:
    """Replay ``log`` through ``model`` into the directory ``out`` (see the module docstring), atomically."""
    loaded = load(model, root)
    episode, logged = read_log(log, loaded, mapping)
    result = replay_episode(episode, loaded, logged=logged, exact=exact, progress=progress)
    with atomic_dir(out, overwrite=overwrite) as tmp:
        _write_replay(tmp, log, mapping, episode, loaded, result)
    return result, Path(out)


def _write_replay(tmp: Path, log: str | Path, mapping: str | Path | None, episode: Episode, loaded: LoadedModel,
                  result: Replay) -> None:
    n, d = result.mu.shape
    topic = latent_topic(result.mu, result.log_var, result.mu, np.zeros(0, dtype=np.uint32),
                         np.zeros((n, 0), dtype=np.float32), np.zeros(n), np.zeros(n, dtype=np.uint32),
                         result.stamps_ns)
    write_episode(tmp / REPLAY_MCAP, episode, extra=[topic])
    pq.write_table(result.table(), tmp / LATENT_TABLE)
    info = {
        "format": "oscdata-replay-v1",
        "source": str(log),
        "mapping": None if mapping is None else str(mapping),
        "model_id": loaded.model_id,
        "model_path": str(loaded.path),
        "robot": episode.layout.robot,
        "ticks": len(episode),
        "windows": n,
        "latent_dim": d,
        "first_anchor_tick": int(result.ticks[0]),
        "exact": result.exact,
        "latent_stamp": "each /latent message and table row carries the stamp of its window's anchor tick",
        "comparison_with_logged_latent": result.comparison,
        "package_version": __version__,
    }
    (tmp / REPLAY_INFO).write_text(json_text(info))
