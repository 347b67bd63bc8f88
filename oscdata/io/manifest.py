"""The dataset manifest (``manifest.json``): its shape, reading, validation against its JSON Schema, writing.

The :class:`Manifest` TypedDicts mirror ``schemas/dataset-manifest.schema.json`` (the schema is
what a file is checked against; the types are what code reads after that check). The dataset
card (``README.md``) is rendered from the manifest alone and written with it.
"""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any, NotRequired, TypedDict, cast

import jsonschema

from ..errors import FormatError, NotADatasetError
from .atomic import json_text, write_text_atomic
from .card import render_dataset_card

MANIFEST = "manifest.json"
CARD = "README.md"
SCHEMA_VERSION = 1


class Generator(TypedDict):
    """What produced the data: generator name, package version, its configuration."""

    name: str
    package_version: str
    config: dict[str, Any]


class RobotModel(TypedDict):
    """The robot model file the data was simulated with and its SHA-256 (``None`` when there is none)."""

    file: str
    sha256: str | None


class Counts(TypedDict):
    """Number of episodes and of frames (ticks) over all episodes."""

    episodes: int
    frames: int


class Durations(TypedDict):
    """Total, shortest and longest episode duration in seconds."""

    total_s: float
    min_episode_s: float
    max_episode_s: float


class TopicEntry(TypedDict):
    """One MCAP topic and its ROS 2 message type."""

    topic: str
    type: str


class EpisodeEntry(TypedDict):
    """One episode: index, ticks, task, its generator's notes, and its MCAP file when the dataset has one."""

    index: int
    length: int
    task: str
    meta: NotRequired[dict[str, Any]]
    mcap: NotRequired[str]


class Manifest(TypedDict):
    """The whole ``manifest.json``."""

    schema_version: int
    name: str
    version: str
    content_hash: str
    robot: str
    robot_type: str
    rate_hz: int
    task: NotRequired[str]
    layout: list[dict[str, Any]]
    generator: Generator
    seeds: dict[str, Any]
    robot_model: RobotModel
    counts: Counts
    durations: Durations
    quality: dict[str, Any]
    formats: list[str]
    topics: NotRequired[list[TopicEntry]]
    source: NotRequired[dict[str, Any]]
    episodes: list[EpisodeEntry]


@cache
def manifest_schema() -> dict[str, Any]:
    """The manifest's JSON Schema as shipped in ``schemas/``."""
    return json.loads(files("oscdata._schemas").joinpath("dataset-manifest.schema.json").read_text())


def schema_problems(manifest: Manifest | dict[str, Any]) -> list[str]:
    """One line per place where ``manifest`` violates the schema."""
    validator = jsonschema.Draft202012Validator(manifest_schema())
    problems = []
    for err in sorted(validator.iter_errors(manifest), key=lambda e: list(e.absolute_path)):
        where = "/".join(str(p) for p in err.absolute_path) or "(root)"
        problems.append(f"manifest {where}: {err.message}")
    return problems


def read_manifest(root: str | Path) -> Manifest:
    """Read and validate ``root/manifest.json``; a clear error if ``root`` is not a dataset."""
    root = Path(root)
    path = root / MANIFEST
    if not root.exists():
        raise NotADatasetError(root, "no such directory")
    if not root.is_dir():
        raise NotADatasetError(root, "not a dataset directory (it is a file)")
    if not path.is_file():
        raise NotADatasetError(root, f"not a dataset (no {MANIFEST})")
    try:
        manifest = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"not valid JSON ({exc})", path=path) from None
    if not isinstance(manifest, dict):
        raise FormatError("manifest must be a JSON object", path=path)
    problems = schema_problems(manifest)
    if problems:
        raise FormatError(problems[0] + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""), path=path)
    return cast(Manifest, manifest)


def dumps_manifest(manifest: Manifest) -> str:
    """Canonical JSON text of a manifest (sorted keys, so identical content gives identical bytes)."""
    return json_text(manifest)


def write_manifest(root: str | Path, manifest: Manifest) -> None:
    """Validate ``manifest``, then write ``root/manifest.json`` and the card ``root/README.md``, each atomically."""
    problems = schema_problems(manifest)
    if problems:
        raise FormatError("refusing to write an invalid manifest: " + problems[0])
    write_text_atomic(Path(root, MANIFEST), dumps_manifest(manifest))
    write_text_atomic(Path(root, CARD), render_dataset_card(manifest))
