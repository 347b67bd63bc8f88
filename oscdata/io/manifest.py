"""The dataset manifest (``manifest.json``): reading, validation against its JSON Schema, writing."""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any

import jsonschema

from ..errors import FormatError, NotADatasetError
from .atomic import json_text

MANIFEST = "manifest.json"
SCHEMA_VERSION = 1


@cache
def manifest_schema() -> dict[str, Any]:
    """The manifest's JSON Schema as shipped in ``schemas/``."""
    return json.loads(files("oscdata._schemas").joinpath("dataset-manifest.schema.json").read_text())


def schema_problems(manifest: dict[str, Any]) -> list[str]:
    """One line per place where ``manifest`` violates the schema."""
    validator = jsonschema.Draft202012Validator(manifest_schema())
    problems = []
    for err in sorted(validator.iter_errors(manifest), key=lambda e: list(e.absolute_path)):
        where = "/".join(str(p) for p in err.absolute_path) or "(root)"
        problems.append(f"manifest {where}: {err.message}")
    return problems


def read_manifest(root: str | Path) -> dict[str, Any]:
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
        raise FormatError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise FormatError(f"{path}: manifest must be a JSON object")
    problems = schema_problems(manifest)
    if problems:
        raise FormatError(f"{path}: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""))
    return manifest


def dumps_manifest(manifest: dict[str, Any]) -> str:
    """Canonical JSON text of a manifest (sorted keys, so identical content gives identical bytes)."""
    return json_text(manifest)


def write_manifest(root: str | Path, manifest: dict[str, Any]) -> None:
    """Validate and write ``root/manifest.json``."""
    problems = schema_problems(manifest)
    if problems:
        raise FormatError("refusing to write an invalid manifest: " + problems[0])
    Path(root, MANIFEST).write_text(dumps_manifest(manifest))
