"""Publishing a model as a Hugging Face model repo: uploaded, or written as the same layout locally."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from huggingface_hub import CommitOperationAdd, HfApi

from ..errors import OscError
from ..io.atomic import atomic_dir
from .files import MODEL_FILES
from .registry import ModelEntry


@dataclass(frozen=True)
class PublishFile:
    """One file of a model repo: its path in the repo, the local file and its size."""

    path_in_repo: str
    local: Path
    size: int


def publish_files(entry: ModelEntry) -> list[PublishFile]:
    """The files a model repo gets, in the Hugging Face model-repo layout (all at the repo root)."""
    out = []
    for f in MODEL_FILES:
        p = entry.path / f
        if not p.is_file():
            raise OscError(f"{entry.path}: model directory is missing {f}")
        out.append(PublishFile(f, p, p.stat().st_size))
    return out


def publish(entry: ModelEntry, repo_id: str, *, to: str | Path | None = None, dry_run: bool = False,
            token: str | None = None, private: bool = False,
            revision: str | None = None) -> tuple[list[PublishFile], str]:
    """Publish a model as a Hugging Face model repo.

    ``to``: write the repo layout into that (new) local directory instead of uploading;
    ``dry_run``: only list what would be written or uploaded. Returns the files and where they
    went (the directory, the commit URL, or a description of the dry run).
    """
    if repo_id.count("/") != 1 or not all(repo_id.split("/")):
        raise OscError(f"repo id {repo_id!r} must look like namespace/name")
    items = publish_files(entry)
    if dry_run:
        where = f"dry run: would write {to}" if to is not None else f"dry run: would upload to {repo_id}"
        return items, where
    if to is not None:
        dest = Path(to)
        if dest.exists() and any(dest.iterdir()):
            raise OscError(f"{dest} already exists and is not empty")
        with atomic_dir(dest) as tmp:
            for it in items:
                shutil.copy2(it.local, tmp / it.path_in_repo)
        return items, str(dest)
    api = HfApi(token=token)
    api.create_repo(repo_id, repo_type="model", private=private, exist_ok=True)
    ops = [CommitOperationAdd(path_in_repo=it.path_in_repo, path_or_fileobj=str(it.local)) for it in items]
    info = api.create_commit(repo_id, ops, repo_type="model", revision=revision,
                             commit_message=f"oscdata model {entry.name}/{entry.model_id}")
    return items, str(getattr(info, "commit_url", repo_id))
