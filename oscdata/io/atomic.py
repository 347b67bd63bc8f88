"""Atomic output: directories built under a hidden ``.<name>.partial`` sibling and files under
``.<name>.<pid>.tmp``, each renamed into place when complete.

Every writer of the package that must not leave a half-written file under its final name goes
through here (MCAP and LeRobot files, manifests, cards, model files).
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import OscError


def partial_dir(out: str | Path) -> Path:
    """The hidden sibling an output directory is built in."""
    out = Path(out)
    return out.parent / f".{out.name}.partial"


def replace_dir(src: Path, dst: Path) -> None:
    """Rename ``src`` to ``dst``; an existing ``dst`` is moved aside first and removed afterwards."""
    old = dst.parent / f".{dst.name}.old"
    if old.exists():
        shutil.rmtree(old)
    if dst.exists():
        dst.rename(old)
    src.rename(dst)
    if old.exists():
        shutil.rmtree(old)


@contextmanager
def atomic_dir(out: str | Path, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a fresh temporary directory; on success it replaces ``out``, on error it is removed.

    A reader never sees a half-written ``out``: it is either the previous complete version or the
    new complete one.
    """
    out = Path(out)
    if out.exists() and not overwrite:
        raise OscError(f"{out} already exists")
    tmp = partial_dir(out)
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    replace_dir(tmp, out)


def temp_path(path: str | Path) -> Path:
    """The hidden sibling a file is written under before its rename (one per process, so that
    concurrent writers of one path never share a temporary file)."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


class PendingFile:
    """A file written under :func:`temp_path` over several steps: :meth:`commit` renames it into
    place, :meth:`discard` removes it. :func:`atomic_file` is the one-step form."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.tmp = temp_path(self.path)

    def commit(self) -> None:
        """Rename the finished temporary file to its final name (replacing what was there)."""
        os.replace(self.tmp, self.path)

    def discard(self) -> None:
        """Remove the temporary file, if it was created."""
        self.tmp.unlink(missing_ok=True)


@contextmanager
def atomic_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling path to write; on success it replaces ``path``, on error it is removed."""
    pending = PendingFile(path)
    try:
        yield pending.tmp
    except BaseException:
        pending.discard()
        raise
    pending.commit()


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    with atomic_file(path) as tmp:
        tmp.write_text(text)


def json_text(obj: Any) -> str:
    """``obj`` as indented JSON with sorted keys and no NaN (identical content, identical bytes)."""
    return json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as :func:`json_text` to ``path`` through a temporary file and a rename."""
    write_text_atomic(path, json_text(obj))
