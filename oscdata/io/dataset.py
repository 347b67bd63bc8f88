"""Dataset directories: atomic, resumable building and reading of ``manifest.json`` + ``mcap/`` + ``lerobot/``.

A dataset under construction lives in a hidden sibling directory ``.<name>.partial``; every
finished episode is stored there as its own MCAP file (written atomically), so an interrupted
build resumes where it stopped. ``commit`` writes the LeRobot copy, the manifest and the card
and renames the directory to its final name: an incomplete dataset is never visible there.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import FormatError, OscError
from ..layout import Episode, Layout, get_layout
from ..progress import Progress
from .atomic import partial_dir, replace_dir, write_text_atomic
from .hashing import ContentHasher
from .lerobot import LeRobotReader, LeRobotWriter
from .manifest import SCHEMA_VERSION, EpisodeEntry, Manifest, read_manifest, write_manifest
from .mcap import read_episode, topic_table, write_episode

FORMATS = ("mcap", "lerobot")
BUILD_STATE = "build.json"


def episode_file(index: int) -> str:
    """Relative path of episode ``index``'s MCAP file inside a dataset."""
    return f"mcap/episode_{index:06d}.mcap"


def parse_formats(text: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """``"mcap,lerobot"`` → ``("mcap", "lerobot")``, rejecting unknown formats."""
    items = [s.strip() for s in (text.split(",") if isinstance(text, str) else text) if s.strip()]
    bad = [s for s in items if s not in FORMATS]
    if bad or not items:
        raise OscError(f"unknown format(s) {', '.join(bad) or '(none)'}; choose from {', '.join(FORMATS)}")
    return tuple(f for f in FORMATS if f in items)


class DatasetBuilder:
    """Builds a dataset directory atomically and resumably.

    ``fingerprint`` identifies what is being built (generator config, formats, package version):
    a partial directory left by a build with a different fingerprint is discarded, one with the
    same fingerprint is resumed.
    """

    def __init__(
        self,
        out: str | Path,
        layout: Layout,
        *,
        name: str | None = None,
        version: str = "1.0.0",
        generator: dict[str, Any],
        seeds: dict[str, Any],
        robot_model: dict[str, Any],
        formats: tuple[str, ...] = FORMATS,
        overwrite: bool = False,
        resume: bool = True,
    ) -> None:
        self.out = Path(out)
        self.layout = layout
        self.name = name or self.out.name
        self.version = version
        self.generator = {"package_version": __version__, **generator}
        self.seeds = seeds
        self.robot_model = robot_model
        self.formats = parse_formats(formats)
        if self.out.exists() and not overwrite:
            raise OscError(f"{self.out} already exists (pass --overwrite to replace it)")
        self.partial = partial_dir(self.out)
        fingerprint = json.dumps({"generator": self.generator, "formats": self.formats, "seeds": seeds,
                                  "layout": layout.describe()}, sort_keys=True)
        state_path = self.partial / BUILD_STATE
        if self.partial.exists():
            same = state_path.is_file() and state_path.read_text() == fingerprint
            if not (resume and same):
                shutil.rmtree(self.partial)
        (self.partial / "mcap").mkdir(parents=True, exist_ok=True)
        write_text_atomic(state_path, fingerprint)
        self._meta: dict[int, dict[str, Any]] = {}
        self._load_meta()

    def _meta_path(self, index: int) -> Path:
        return self.partial / "mcap" / f"episode_{index:06d}.json"

    def _load_meta(self) -> None:
        for p in sorted((self.partial / "mcap").glob("episode_*.json")):
            index = int(p.stem.split("_")[1])
            if (self.partial / episode_file(index)).is_file():
                self._meta[index] = json.loads(p.read_text())

    def discard(self) -> None:
        """Give up this build: remove the partial directory (nothing is left to resume)."""
        shutil.rmtree(self.partial, ignore_errors=True)

    def completed(self) -> set[int]:
        """Indices of episodes already stored (from this build or a resumed one)."""
        return set(self._meta)

    def episode_path(self, index: int) -> Path:
        """Where episode ``index``'s MCAP file goes in the partial directory (workers may write it)."""
        return self.partial / episode_file(index)

    def add_episode(self, index: int, episode: Episode, *, written: bool = False) -> None:
        """Store episode ``index``. With ``written=True`` its MCAP file is already at ``episode_path``."""
        if episode.layout.robot != self.layout.robot:
            raise OscError(f"episode of robot {episode.layout.robot} added to a {self.layout.robot} dataset")
        if not written:
            write_episode(self.episode_path(index), episode)
        info = {"length": len(episode), "task": episode.task, "meta": episode.meta}
        write_text_atomic(self._meta_path(index), json.dumps(info, sort_keys=True))
        self._meta[index] = info

    def commit(self, *, quality: dict[str, Any] | Callable[[list[Episode]], dict[str, Any]] | None = None,
               source: dict[str, Any] | None = None, progress: Progress | None = None) -> Path:
        """Write LeRobot, manifest and card, then rename the directory to its final name.

        Episode indices must be exactly ``0..n-1``. ``quality`` is a dict of metrics or a function
        computing them from all episodes (as read back from the stored files). ``progress`` is
        called with frames processed.
        """
        indices = sorted(self._meta)
        if indices != list(range(len(indices))):
            missing = sorted(set(range(max(indices, default=-1) + 1)) - set(indices))
            raise OscError(f"cannot commit {self.name}: episodes missing: {missing[:10]}")
        if not indices:
            raise OscError(f"cannot commit {self.name}: no episodes")
        hasher = ContentHasher()
        kept = self._read_back(hasher, keep=callable(quality), progress=progress)
        if callable(quality):
            quality = quality(kept)
            del kept
        for p in (self.partial / "mcap").glob("episode_*.json"):
            p.unlink()
        if "mcap" not in self.formats:
            shutil.rmtree(self.partial / "mcap")
        (self.partial / BUILD_STATE).unlink()
        manifest = self._manifest(hasher.hexdigest(), quality or {})
        if source is not None:
            manifest["source"] = source
        write_manifest(self.partial, manifest)
        replace_dir(self.partial, self.out)
        return self.out

    def _read_back(self, hasher: ContentHasher, *, keep: bool, progress: Progress | None) -> list[Episode]:
        """Read every stored episode once: into the hash and (with the lerobot format) the LeRobot copy.

        Returns the episodes when ``keep`` (for a quality function), else nothing.
        """
        lerobot_dir = self.partial / "lerobot"
        if lerobot_dir.exists():
            shutil.rmtree(lerobot_dir)
        writer = (LeRobotWriter(lerobot_dir, self.layout, robot_type=self.layout.robot_type,
                                fps=self.layout.rate_hz) if "lerobot" in self.formats else None)
        kept: list[Episode] = []
        for i in sorted(self._meta):
            ep = read_episode(self.episode_path(i), self.layout, recover=False)
            if len(ep) != self._meta[i]["length"]:
                raise FormatError(f"holds {len(ep)} ticks, {self._meta[i]['length']} were written",
                                  path=self.episode_path(i))
            ep.task, ep.meta = self._meta[i]["task"], self._meta[i]["meta"]
            hasher.update(ep)
            if keep:
                kept.append(ep)
            if writer is not None:
                writer.add_episode(ep)
            if progress:
                progress(len(ep))
        if writer is not None:
            writer.finalize()
        return kept

    def _manifest(self, content_hash: str, quality: dict[str, Any]) -> Manifest:
        indices = sorted(self._meta)
        lengths = [int(self._meta[i]["length"]) for i in indices]
        rate = self.layout.rate_hz
        episodes: list[EpisodeEntry] = []
        for i in indices:
            entry: EpisodeEntry = {"index": i, "length": self._meta[i]["length"], "task": self._meta[i]["task"],
                                   "meta": self._meta[i]["meta"]}
            if "mcap" in self.formats:
                entry["mcap"] = episode_file(i)
            episodes.append(entry)
        return {
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
            "version": self.version,
            "content_hash": content_hash,
            "robot": self.layout.robot,
            "robot_type": self.layout.robot_type,
            "rate_hz": rate,
            "task": self.layout.task,
            "layout": self.layout.describe(),
            "generator": self.generator,
            "seeds": self.seeds,
            "robot_model": self.robot_model,
            "counts": {"episodes": len(indices), "frames": int(sum(lengths))},
            "durations": {"total_s": sum(lengths) / rate, "min_episode_s": min(lengths) / rate,
                          "max_episode_s": max(lengths) / rate},
            "quality": quality,
            "formats": list(self.formats),
            "topics": [{"topic": t.topic, "type": t.msgtype} for t in topic_table(self.layout)],
            "episodes": episodes,
        }


def write_dataset(out: str | Path, layout: Layout, episodes: list[Episode], **kwargs: Any) -> Path:
    """Write in-memory episodes as a complete dataset (convenience for tests, imports and conversions)."""
    quality = kwargs.pop("quality", None)
    source = kwargs.pop("source", None)
    builder = DatasetBuilder(out, layout, resume=False, **kwargs)
    for i, ep in enumerate(episodes):
        builder.add_episode(i, ep)
    return builder.commit(quality=quality, source=source)


class Dataset:
    """A committed dataset directory, opened read-only."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.manifest: Manifest = read_manifest(self.root)
        self.layout = get_layout(self.manifest["robot"])

    @property
    def name(self) -> str:
        """Dataset name from the manifest."""
        return str(self.manifest["name"])

    @property
    def formats(self) -> list[str]:
        """Formats present in the directory."""
        return list(self.manifest["formats"])

    @property
    def num_episodes(self) -> int:
        """Number of episodes."""
        return int(self.manifest["counts"]["episodes"])

    @property
    def num_frames(self) -> int:
        """Number of ticks over all episodes."""
        return int(self.manifest["counts"]["frames"])

    @property
    def content_hash(self) -> str:
        """The content hash recorded in the manifest."""
        return str(self.manifest["content_hash"])

    def episode_meta(self, index: int) -> EpisodeEntry:
        """The manifest's entry for episode ``index``."""
        return EpisodeEntry(**self.manifest["episodes"][index])

    def _source(self, source: str | None) -> str:
        source = source or self.formats[0]
        if source not in self.formats:
            raise OscError(f"{self.root}: dataset has no {source} copy (formats: {', '.join(self.formats)})")
        return source

    def _checked(self, entry: EpisodeEntry, ep: Episode, source: str) -> Episode:
        """``ep`` with the manifest's meta (and, from MCAP, its task), once its length is the manifest's.

        A LeRobot copy keeps the task it stores, so that the content hash checks it.
        """
        if len(ep) != entry["length"]:
            where = self.root / entry["mcap"] if source == "mcap" else self.root / "lerobot"
            raise FormatError(f"episode {entry['index']} has {len(ep)} ticks, the manifest says {entry['length']}",
                              path=where)
        if source == "mcap":
            ep.task = entry["task"]
        ep.meta = dict(entry.get("meta", {}))
        return ep

    def episodes(self, source: str | None = None) -> Iterator[Episode]:
        """All episodes in index order, read from ``source`` (``mcap`` or ``lerobot``; default the first present).

        A damaged or truncated file raises :class:`FormatError`: inside a dataset nothing is read around.
        """
        source = self._source(source)
        entries = self.manifest["episodes"]
        if source == "mcap":
            for entry in entries:
                yield self._checked(entry, read_episode(self.root / entry["mcap"], self.layout, recover=False), source)
        else:
            reader = LeRobotReader(self.root / "lerobot", self.layout)
            if reader.num_episodes != len(entries):
                raise FormatError(f"holds {reader.num_episodes} episodes, the manifest lists {len(entries)}",
                                  path=self.root / "lerobot")
            for entry, ep in zip(entries, reader.episodes(), strict=True):
                yield self._checked(entry, ep, source)

    def episode(self, index: int, source: str | None = None) -> Episode:
        """Episode ``index``."""
        if not 0 <= index < self.num_episodes:
            raise OscError(f"{self.root}: no episode {index} (dataset has {self.num_episodes})")
        source = self._source(source)
        entry = self.manifest["episodes"][index]
        if source == "mcap":
            ep = read_episode(self.root / entry["mcap"], self.layout, recover=False)
        else:
            ep = LeRobotReader(self.root / "lerobot", self.layout).read_episode(index)
        return self._checked(entry, ep, source)


def open_dataset(path: str | Path) -> Dataset:
    """Open a dataset directory (a clear error if ``path`` is not one)."""
    return Dataset(path)
