"""The distribution ships every package: cli/, schemas/ and pipelines/ inside oscdata."""

from __future__ import annotations

import tomllib
from importlib.resources import files
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed_in_pyproject() -> None:
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    mapping = {v: k for k, v in cfg["package-dir"].items()}
    found = set()
    for init in ROOT.glob("**/__init__.py"):
        rel = init.parent.relative_to(ROOT)
        if rel.parts[0] in (".venv", "tests", "benchmarks", "build") or rel.parts[0].startswith("."):
            continue
        top = mapping.get(rel.parts[0], rel.parts[0])
        found.add(".".join([top, *rel.parts[1:]]))
    assert found <= listed, f"packages missing from pyproject.toml: {sorted(found - listed)}"


def test_schemas_and_mappings_are_package_data() -> None:
    schemas = files("oscdata._schemas")
    assert schemas.joinpath("dataset-manifest.schema.json").is_file()
    assert schemas.joinpath("msg/FootStates.msg").is_file()
    assert schemas.joinpath("mappings/a1.toml").is_file()
