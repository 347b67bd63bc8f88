"""Random episodes that respect a layout's physical constraints (for tests and benchmarks)."""

from __future__ import annotations

import numpy as np

from .episode import Episode
from .fields import Layout


def random_episode(layout: Layout, length: int, seed: int = 0) -> Episode:
    """An episode of ``length`` ticks with random values of the right shape, dtype and constraints.

    Quaternions are unit xyzw, ``gravity`` is a unit vector, bool fields are random, the rest is
    smooth random-walk data, so compression and codecs see realistic, not constant, bytes.
    """
    rng = np.random.default_rng(seed)
    data: dict[str, np.ndarray] = {}
    for f in layout.fields:
        shape = (length, *f.shape)
        if f.dtype == "bool":
            data[f.name] = rng.random(shape) < 0.5
            continue
        walk = np.cumsum(rng.normal(0.0, 0.01, size=shape), axis=0) + rng.normal(0.0, 1.0, size=(1, *f.shape))
        if f.name.endswith("quat") or f.name == "gravity":
            walk /= np.linalg.norm(walk, axis=-1, keepdims=True)
        data[f.name] = walk.astype(f.np_dtype)
    return Episode(layout, data, meta={"synthetic_seed": seed})
