"""Content hash: depends on the data only."""

from __future__ import annotations

import numpy as np

from oscdata.io.hashing import content_hash
from oscdata.layout import QUADRUPED
from oscdata.layout.synthetic import random_episode


def test_hash_is_stable_and_sensitive() -> None:
    eps = [random_episode(QUADRUPED, 50, seed=s) for s in range(3)]
    h = content_hash(eps)
    assert h == content_hash([random_episode(QUADRUPED, 50, seed=s) for s in range(3)])
    assert h.startswith("sha256:") and len(h) == 71
    changed = [random_episode(QUADRUPED, 50, seed=s) for s in range(3)]
    changed[1].data["joint_pos"][7, 2] = np.nextafter(changed[1].data["joint_pos"][7, 2], np.float32(9))
    assert content_hash(changed) != h
    assert content_hash(eps[::-1]) != h


def test_hash_separates_episode_boundaries() -> None:
    ep = random_episode(QUADRUPED, 40, seed=1)
    assert content_hash([ep]) != content_hash([ep.slice(0, 20), ep.slice(20, 40)])


def test_hash_ignores_memory_layout() -> None:
    ep = random_episode(QUADRUPED, 30, seed=2)
    ep2 = random_episode(QUADRUPED, 30, seed=2)
    ep2.data = {k: np.asfortranarray(v) for k, v in ep2.data.items()}
    assert content_hash([ep]) == content_hash([ep2])
