"""Atomic directory output: build under a hidden ``.<name>.partial`` sibling, rename when complete."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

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
