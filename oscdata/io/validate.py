"""Dataset validation: manifest, content hash, MCAP integrity and LeRobot invariants."""

from __future__ import annotations

from pathlib import Path

from ..errors import OscError
from ..progress import Progress
from .dataset import Dataset
from .hashing import ContentHasher
from .lerobot import validate_lerobot
from .mcap import check_mcap


def validate_dataset(path: str | Path, progress: Progress | None = None) -> list[str]:
    """One line per problem found in the dataset at ``path`` (empty when it is valid).

    Checks the manifest against its schema and the code's layout, every MCAP file's integrity
    (magic, CRCs, indexes, statistics), every LeRobot invariant, and that the episodes read back
    from each format hash to the manifest's content hash. ``progress`` gets frames checked.
    """
    try:
        ds = Dataset(path)
    except OscError as exc:
        return [str(exc)]
    problems: list[str] = []
    m = ds.manifest
    if m["layout"] != ds.layout.describe():
        problems.append(f"manifest layout differs from the {ds.layout.robot} layout of this oscdata version")
    entries = m["episodes"]
    if [e["index"] for e in entries] != list(range(len(entries))):
        problems.append("manifest episodes are not indexed 0..n-1 in order")
    if len(entries) != m["counts"]["episodes"]:
        problems.append(f"manifest lists {len(entries)} episodes but counts.episodes is {m['counts']['episodes']}")
    if sum(e["length"] for e in entries) != m["counts"]["frames"]:
        problems.append("manifest episode lengths do not sum to counts.frames")
    root = Path(path)
    if "mcap" in ds.formats:
        for e in entries:
            f = root / e.get("mcap", "")
            if not e.get("mcap") or not f.is_file():
                problems.append(f"episode {e['index']}: MCAP file {e.get('mcap')} missing")
                continue
            problems += [f"{e['mcap']}: {p}" for p in check_mcap(f)]
    if "lerobot" in ds.formats:
        lr = root / "lerobot"
        if not lr.is_dir():
            problems.append("lerobot/ missing although the manifest lists the lerobot format")
        else:
            problems += [f"lerobot: {p}" for p in validate_lerobot(lr, ds.layout)]
    if problems:
        return problems
    for source in ds.formats:
        hasher = ContentHasher()
        try:
            for ep in ds.episodes(source):  # raises where an episode's length is not the manifest's
                hasher.update(ep)
                if progress:
                    progress(len(ep))
        except OscError as exc:
            problems.append(f"{source}: {exc}")
            continue
        if hasher.episodes != len(entries):
            problems.append(f"{source}: {hasher.episodes} episodes read, manifest lists {len(entries)}")
        elif hasher.hexdigest() != ds.content_hash:
            problems.append(f"{source}: content hash {hasher.hexdigest()} does not match the manifest's "
                            f"{ds.content_hash}")
    return problems
