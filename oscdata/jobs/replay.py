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

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from .. import __version__
from ..analysis.replay import compare_latents
from ..control.encoding import encode_every_window
from ..errors import OscError
from ..io.rosbag_import import import_rosbag, load_mapping
from ..io.runlog import read_run, run_mcap, write_replay
from ..layout import Episode
from ..model import LoadedModel, load
from ..progress import Progress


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


def replay_episode(episode: Episode, loaded: LoadedModel, *, logged: dict[str, np.ndarray] | None = None,
                   exact: bool | None = None, batch: int = 4096,
                   progress: Progress | None = None) -> Replay:
    """Encode every full window of ``episode`` (anchors r(N−1) … T−1, one per tick).

    ``exact`` encodes one window at a time on one thread, as a live loop does, so a deployment's
    logged latents are reproduced bit for bit (batched matrix products round differently, by a
    few float32 units in the last place); by default it is on when ``logged`` latents are given.
    """
    exact = logged is not None if exact is None else exact
    ticks, mu, log_var = encode_every_window(loaded, episode, exact=exact, batch=batch, progress=progress)
    period = episode.layout.period_ns
    comparison = compare_latents(ticks, mu, log_var, logged, period) if logged is not None else None
    return Replay(episode, ticks, ticks * period, mu, log_var, logged, comparison, exact)


def replay(log: str | Path, model: str | Path, out: str | Path, *, root: str | Path = "models",
           mapping: str | Path | None = None, exact: bool | None = None,
           progress: Progress | None = None, overwrite: bool = True) -> tuple[Replay, Path]:
    """Replay ``log`` through ``model`` into the directory ``out`` (see the module docstring), atomically."""
    loaded = load(model, root)
    episode, logged = read_log(log, loaded, mapping)
    result = replay_episode(episode, loaded, logged=logged, exact=exact, progress=progress)
    n, d = result.mu.shape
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
    write_replay(out, episode, result.mu, result.log_var, result.stamps_ns, result.table(), info,
                 overwrite=overwrite)
    return result, Path(out)
