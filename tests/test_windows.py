"""Eq. 1 windows: the vectorised store agrees with a naive per-k reference."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from oscdata.errors import OscError
from oscdata.layout import ARM, QUADRUPED, Episode
from oscdata.layout.synthetic import random_episode
from oscdata.windows import Split, WindowStore, build_store, preset
from oscdata.windows.index import valid_anchors


def _naive_sample(spec, ep, t: int, names, k0: int) -> list[float]:
    """Features of tick ``t`` of ``ep``, the base pose relative to the pose at tick ``k0``."""
    row: list[float] = []
    R0 = Rotation.from_quat(ep.data["base_quat"][k0].astype(np.float64)).as_matrix() if spec.control_frame else None
    for n in names:
        v = ep.data[n][t].astype(np.float64).reshape(-1)
        if R0 is not None and n == "base_pos":
            v = R0.T @ (v - ep.data["base_pos"][k0].astype(np.float64))
        elif R0 is not None and n == "base_quat":
            Rr = R0.T @ Rotation.from_quat(v).as_matrix()
            v = np.concatenate([Rr[:, 0], Rr[:, 1]])
        row += list(v)
    return row


def naive_windows(spec, episodes):
    """Per-window loops over episodes, using scipy for the control frame."""
    xs, ys, acts, cons = [], [], [], []
    r, N, M, J = spec.stride, spec.history, spec.horizon, spec.contact_horizon
    for ep in episodes:
        for k in range(r * (N - 1), len(ep) - r * max(M, J - 1, 0)):
            k0 = k - r * (N - 1)
            xs.append([_naive_sample(spec, ep, k - r * (N - 1 - j), spec.inputs, k0) for j in range(N)])
            ys.append([_naive_sample(spec, ep, k + r * m, spec.targets, k0) for m in range(M + 1)])
            acts.append(ep.data[spec.action][k])
            if spec.contact:
                cons.append([ep.data[spec.contact][k + r * j] for j in range(J)])
    return np.array(xs), np.array(ys), np.array(acts), np.array(cons)


def _store(tmp: Path, spec, episodes) -> WindowStore:
    return build_store(iter(episodes), [len(e) for e in episodes], spec, tmp / "w",
                       dataset={"name": "t", "content_hash": "x"})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(N=st.integers(1, 6), r=st.integers(1, 4), M=st.integers(0, 4), J=st.integers(0, 5),
       lengths=st.lists(st.integers(1, 40), min_size=1, max_size=4), seed=st.integers(0, 1000))
def test_store_matches_naive_reference(tmp_path: Path, N: int, r: int, M: int, J: int, lengths: list[int],
                                       seed: int) -> None:
    spec = replace(preset("trot"), history=N, stride=r, horizon=M, contact_horizon=J, val_fraction=0.0)
    episodes = [random_episode(QUADRUPED, L, seed=seed + i) for i, L in enumerate(lengths)]
    x_ref, y_ref, a_ref, c_ref = naive_windows(spec, episodes)
    anchors, _ = valid_anchors(spec, lengths)
    assert len(anchors) == len(x_ref)
    if spec.span > max(lengths):
        with pytest.raises(OscError, match="longest episode"):
            _store(tmp_path, spec, episodes)
        return
    store = _store(tmp_path, spec, episodes)
    b = store.gather(store.anchors, normalise=False)
    np.testing.assert_allclose(b.x, x_ref, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(b.y, y_ref, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(b.action, a_ref)
    if J:
        np.testing.assert_array_equal(b.contact, c_ref)


@pytest.mark.parametrize("drop", [("inputs", "base_pos"), ("inputs", "base_quat"), ("targets", "base_pos"),
                                  ("targets", "base_quat")])
def test_pose_features_when_a_spec_keeps_only_part_of_the_pose(tmp_path: Path, drop: tuple[str, str]) -> None:
    side, field = drop
    base = preset("trot")
    spec = replace(base, history=4, stride=2, horizon=3, contact_horizon=2, val_fraction=0.0,
                   **{side: tuple(n for n in getattr(base, side) if n != field)})
    episodes = [random_episode(QUADRUPED, L, seed=7 + i) for i, L in enumerate((30, 24))]
    x_ref, y_ref, _, _ = naive_windows(spec, episodes)
    b = _store(tmp_path, spec, episodes).gather(valid_anchors(spec, [30, 24])[0], normalise=False)
    np.testing.assert_allclose(b.x, x_ref, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(b.y, y_ref, rtol=1e-5, atol=1e-5)


def test_anchors_outside_the_store_are_an_error(tmp_path: Path) -> None:
    spec = replace(preset("trot"), history=4, stride=2, horizon=3, contact_horizon=2, val_fraction=0.0)
    store = _store(tmp_path, spec, [random_episode(QUADRUPED, 30, seed=1)])
    for bad in ([spec.past_ticks - 1], [30], [10**6]):
        with pytest.raises(OscError, match="outside the store"):
            store.gather(np.array(bad))


def test_short_episodes_yield_no_windows() -> None:
    spec = preset("trot")
    anchors, ep = valid_anchors(spec, [spec.span - 1, spec.span, spec.span + 2])
    assert len(anchors) == 4 and set(ep.tolist()) == {1, 2}
    assert anchors[0] == (spec.span - 1) + spec.past_ticks


def test_unknown_field_and_oversized_window_are_clear(tmp_path: Path) -> None:
    with pytest.raises(OscError, match="lacks"):
        replace(preset("reach"), inputs=("joint_pos", "wrist_cam")).validate()
    eps = [random_episode(ARM, 10)]
    with pytest.raises(OscError, match="needs 21 ticks .* longest episode has 10"):
        _store(tmp_path, replace(preset("reach"), history=21), eps)


def test_constant_columns_do_not_make_nan(tmp_path: Path) -> None:
    eps = [random_episode(ARM, 50, seed=i) for i in range(4)]
    for e in eps:
        e.data["goal_pos"][:, 2] = 0.02
    store = _store(tmp_path, preset("reach"), [Episode(ARM, e.data) for e in eps])
    b = store.gather(store.split(Split.TRAIN))
    assert np.isfinite(b.x).all() and np.isfinite(b.y).all()
    assert "goal_pos.z" in store.info["stats"]["constant_columns"]
    np.testing.assert_allclose(b.x[..., store.info["input_features"].index("goal_pos.z")], 0.0, atol=1e-6)


def test_split_is_by_episode_and_stats_from_train_only(tmp_path: Path) -> None:
    eps = [random_episode(ARM, 30, seed=i) for i in range(10)]
    eps[0].data["joint_pos"][:] += 100.0  # an outlier episode, only in one split
    store = _store(tmp_path, replace(preset("reach"), val_fraction=0.3, split_seed=1), eps)
    tr, va = set(store.train_episodes.tolist()), set(store.val_episodes.tolist())
    assert not tr & va and len(va) == 3 and tr | va == set(range(10))
    means = np.mean(np.concatenate([eps[i].data["joint_pos"] for i in sorted(tr)]), axis=0)
    np.testing.assert_allclose(store.x_mean[:7], means, rtol=1e-4, atol=1e-4)


def _episodes_then(episodes: list[Episode], failure: BaseException):
    """The episodes, then ``failure`` raised where the next one would be read (a damaged file, Ctrl-C)."""
    yield from episodes
    raise failure


@pytest.mark.parametrize("failure", [OscError("episode 2: damaged file"), KeyboardInterrupt()],
                         ids=["bad episode", "interrupted"])
def test_a_failed_build_leaves_nothing_behind(tmp_path: Path, failure: BaseException) -> None:
    spec = preset("reach")
    eps = [random_episode(ARM, 20, seed=i) for i in range(3)]
    with pytest.raises(type(failure)):
        build_store(_episodes_then(eps[:2], failure), [20] * 3, spec, tmp_path / "w",
                    dataset={"name": "t", "content_hash": "x"})
    assert list(tmp_path.iterdir()) == []  # neither the store nor its .w.partial sibling


def test_a_failed_rebuild_keeps_the_complete_store(tmp_path: Path) -> None:
    spec = preset("reach")
    eps = [random_episode(ARM, 20, seed=i) for i in range(3)]
    before = _store(tmp_path, spec, eps)
    files = {p.name: p.read_bytes() for p in before.root.iterdir()}
    short = [*eps[:2], random_episode(ARM, 15, seed=9)]
    with pytest.raises(OscError, match="episode 2 has 15 ticks, expected 20"):
        build_store(iter(short), [20] * 3, spec, tmp_path / "w", dataset={"name": "t", "content_hash": "x"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w"]
    assert {p.name: p.read_bytes() for p in (tmp_path / "w").iterdir()} == files
    with pytest.raises(OscError, match="got more episodes than the 2 expected"):
        build_store(iter(eps), [20] * 2, spec, tmp_path / "v", dataset={"name": "t", "content_hash": "x"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w"]
