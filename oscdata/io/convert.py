"""Add a dataset's missing format (MCAP ↔ LeRobot) in place, or write a converted copy elsewhere."""

from __future__ import annotations

from pathlib import Path
from typing import cast

from ..errors import OscError
from ..progress import Progress
from .atomic import atomic_dir
from .dataset import FORMATS, Dataset, DatasetBuilder, episode_file
from .lerobot import LeRobotWriter
from .manifest import EpisodeEntry, Manifest, write_manifest
from .mcap import write_episode


def convert_dataset(path: str | Path, to: str, *, out: str | Path | None = None,
                    progress: Progress | None = None) -> Path:
    """Write the ``to`` format (``mcap`` or ``lerobot``) of the dataset at ``path``.

    Without ``out`` the format is added to the dataset itself: it is written under a temporary
    name, renamed into place, and only then listed in the manifest. With ``out`` a new dataset
    holding only the ``to`` format is written there atomically. ``progress`` gets frames done.
    """
    if to not in FORMATS:
        raise OscError(f"unknown format {to!r}; choose from {', '.join(FORMATS)}")
    ds = Dataset(path)
    source = next(f for f in ds.formats if f != to) if to in ds.formats and len(ds.formats) > 1 else ds.formats[0]
    if out is not None:
        return _convert_copy(ds, source, to, Path(out), progress)
    if to in ds.formats:
        raise OscError(f"{path}: dataset already has a {to} copy")
    root = Path(path)
    manifest = cast(Manifest, dict(ds.manifest))
    with atomic_dir(root / to, overwrite=False) as tmp:
        if to == "lerobot":
            _write_lerobot(ds, source, tmp, progress)
        else:
            manifest["episodes"] = _write_mcap(ds, source, tmp, progress)
    manifest["formats"] = [f for f in FORMATS if f in (*ds.formats, to)]
    write_manifest(root, manifest)
    return root


def _convert_copy(ds: Dataset, source: str, to: str, out: Path, progress: Progress | None) -> Path:
    """A new dataset at ``out`` with only the ``to`` format, built like a generated one."""
    m = ds.manifest
    builder = DatasetBuilder(out, ds.layout, name=out.name, version=m["version"], generator=dict(m["generator"]),
                             seeds=m["seeds"], robot_model=dict(m["robot_model"]), formats=(to,), resume=False)
    try:
        for i, ep in enumerate(ds.episodes(source)):
            builder.add_episode(i, ep)
            if progress:
                progress(len(ep))
        return builder.commit(quality=m["quality"], source=m.get("source"))
    except BaseException:
        builder.discard()  # a copy is made in one go: nothing to resume
        raise


def _write_lerobot(ds: Dataset, source: str, root: Path, progress: Progress | None) -> None:
    writer = LeRobotWriter(root, ds.layout, robot_type=ds.layout.robot_type, fps=ds.layout.rate_hz)
    for ep in ds.episodes(source):
        writer.add_episode(ep)
        if progress:
            progress(len(ep))
    writer.finalize()


def _write_mcap(ds: Dataset, source: str, root: Path, progress: Progress | None) -> list[EpisodeEntry]:
    """One MCAP file per episode under ``root``; returns the manifest's episode entries naming them."""
    entries: list[EpisodeEntry] = []
    for entry, ep in zip(ds.manifest["episodes"], ds.episodes(source), strict=True):
        write_episode(root / Path(episode_file(entry["index"])).name, ep)
        entries.append({**entry, "mcap": episode_file(entry["index"])})
        if progress:
            progress(len(ep))
    return entries
