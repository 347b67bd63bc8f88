"""The compiled stance-force QP: the optimum quadprog finds, feasible forces, the weight carried."""

from __future__ import annotations

import numpy as np
import pytest
import quadprog
from hypothesis import given, settings
from hypothesis import strategies as st

from oscdata.errors import ConfigError
from oscdata.sim.a1_model import ROBOT_MASS
from oscdata.sim.stance_qp import GRAVITY, StanceConfig, StanceQP, solve_qp


@settings(derandomize=True, max_examples=200, deadline=None)
@given(n=st.integers(1, 12), m=st.integers(0, 24), seed=st.integers(0, 2**32 - 1))
def test_solver_finds_quadprogs_optimum(n: int, m: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(n, n))
    g = root @ root.T + 0.1 * np.eye(n)
    a = rng.normal(size=n) * 5
    ct = rng.normal(size=(m, n))
    # feasible by construction: a random point satisfies every constraint with slack
    x0 = rng.normal(size=n)
    b = ct @ x0 - rng.uniform(0.0, 1.0, m)
    x, ok = solve_qp(g, a, ct, b)
    ref = quadprog.solve_qp(g, a, ct.T.copy(), b)[0] if m else np.linalg.solve(g, a)
    assert ok
    assert np.all(ct @ x >= b - 1e-8)
    np.testing.assert_allclose(x, ref, atol=1e-7 * (1 + np.abs(ref).max()))


def _feet(spread: float = 0.18) -> np.ndarray:
    return np.array([[spread, -0.13, -0.27], [spread, 0.13, -0.27], [-spread, -0.13, -0.27], [-spread, 0.13, -0.27]])


def test_standing_robot_carries_its_weight_inside_the_friction_cones() -> None:
    qp = StanceQP(StanceConfig())
    weight = ROBOT_MASS * GRAVITY
    forces = qp.forces(_feet(), np.array([0.0, 0.0, weight, 0.0, 0.0, 0.0]), np.full(4, 180.0))
    np.testing.assert_allclose(forces.sum(axis=0), [0.0, 0.0, weight], atol=0.05)
    np.testing.assert_allclose(forces[:, 2], weight / 4, rtol=0.02)


def test_a_sideways_shove_saturates_the_friction_pyramid() -> None:
    cfg = StanceConfig()
    qp = StanceQP(cfg)
    forces = qp.forces(_feet()[[0, 3]], np.array([200.0, 0.0, 120.0, 0.0, 0.0, 0.0]), np.full(2, 180.0))
    # more sideways force than friction allows: every foot at its cone's edge, none beyond it
    assert np.all(np.abs(forces[:, 0]) <= cfg.friction * forces[:, 2] + 1e-9)
    np.testing.assert_allclose(np.abs(forces[:, 0]), cfg.friction * forces[:, 2], rtol=1e-6)


def test_normal_force_bounds_hold() -> None:
    forces = StanceQP(StanceConfig()).forces(_feet(), np.array([0.0, 0.0, 2000.0, 0.0, 0.0, 0.0]),
                                             np.array([180.0, 180.0, 40.0, 40.0]))
    assert np.all(forces[:, 2] <= np.array([180.0, 180.0, 40.0, 40.0]) + 1e-9)
    np.testing.assert_allclose(forces[:, 2], [180.0, 180.0, 40.0, 40.0], rtol=1e-9)


def test_bad_settings_are_one_clear_error() -> None:
    with pytest.raises(ConfigError, match="regularisation"):
        StanceConfig(regularisation=0.0)
    with pytest.raises(ConfigError, match="fz_max"):
        StanceConfig(fz_max=1.0)
