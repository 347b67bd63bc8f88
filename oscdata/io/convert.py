"""Add a dataset's missing format (MCAP ↔ LeRobot) in place, or write a converted copy elsewhere."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

from ..errors import OscError
from .card import render_dataset_card
from .dataset import FORMATS, Dataset, DatasetBuilder, episode_file
from .lerobot import LeRobotWriter
from .manifest import dumps_manifest, schema_problems
from .mcap_writer import write_episode


def convert_dataset(path: str | Path, to: str, *, out: str | Path | None = None,
                    progress: Callable[[int], None] | None = None) -> Path:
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
        m = ds.manifest
        builder = DatasetBuilder(out, ds.layout, name=Path(out).name, version=m["version"],
                                 generator=m["generator"], seeds=m["seeds"], robot_model=m["robot_model"],
                                 formats=(to,), resume=False)
        for i, ep in enumerate(ds.episodes(source)):
            builder.add_episode(i, ep)
            if progress:
                progress(len(ep))
        return builder.commit(quality=m["quality"], source=m.get("source"))
    if to in ds.formats:
        raise OscError(f"{path}: dataset already has a {to} copy")
    root = Path(path)
    tmp = root / f".{to}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    manifest = dict(ds.manifest)
    if to == "lerobot":
        writer = LeRobotWriter(tmp, ds.layout, robot_type=ds.layout.robot_type, fps=ds.layout.rate_hz)
        for ep in ds.episodes(source):
            writer.add_episode(ep)
            if progress:
                progress(len(ep))
        writer.finalize()
    else:
        tmp.mkdir()
        entries = []
        for entry, ep in zip(manifest["episodes"], ds.episodes(source), strict=True):
            write_episode(tmp / Path(episode_file(entry["index"])).name, ep)
            entries.append({**entry, "mcap": episode_file(entry["index"])})
            if progress:
                progress(len(ep))
        manifest["episodes"] = entries
    tmp.rename(root / to)
    manifest["formats"] = [f for f in FORMATS if f in (*ds.formats, to)]
    problems = schema_problems(manifest)
    if problems:
        raise OscError(problems[0])
    tmp_manifest = root / ".manifest.json.tmp"
    tmp_manifest.write_text(dumps_manifest(manifest))
    os.replace(tmp_manifest, root / "manifest.json")
    (root / "README.md").write_text(render_dataset_card(manifest))
    return root
