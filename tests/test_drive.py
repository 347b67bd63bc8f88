"""Drive signals: exact end points, exact holds, period, continuity, and the drive analysis."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from oscdata.drive import analyse_drive, phase_lag_deg, reaching_drive, walking_drive

finite = st.floats(-10, 10, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(start=st.lists(finite, min_size=2, max_size=6), goal_shift=st.lists(finite, min_size=6, max_size=6),
       T=st.integers(1, 500))
def test_reaching_starts_and_ends_exactly(start: list[float], goal_shift: list[float], T: int) -> None:
    z0 = np.array(start)
    z1 = z0 + np.array(goal_shift[: len(start)])
    r = reaching_drive(z0, z1, T)
    assert r.shape == (T + 1, len(start))
    assert np.array_equal(r[0], z0) and np.array_equal(r[-1], z1)
    assert np.isfinite(r).all()


def test_reaching_is_a_decaying_rotation_and_other_dims_are_linear() -> None:
    z0, z1 = np.array([1.0, 0.0, 2.0, -1.0]), np.array([0.0, 0.0, 0.0, 1.0])
    r = reaching_drive(z0, z1, 10)
    radius = np.hypot(r[:, 0] - z1[0], r[:, 1] - z1[1])
    np.testing.assert_allclose(radius, np.linspace(1, 0, 11), atol=1e-12)
    np.testing.assert_allclose(r[:, 2], np.linspace(2, 0, 11), atol=1e-12)
    np.testing.assert_allclose(r[:, 3], np.linspace(-1, 1, 11), atol=1e-12)
    # start above-left of the goal: the angle decays from atan2(dy, dx) to 0
    r2 = reaching_drive(np.array([0.0, 1.0]), np.zeros(2), 4)
    angles = np.arctan2(r2[:-1, 1], r2[:-1, 0])
    np.testing.assert_allclose(angles, np.pi / 2 * (1 - np.arange(4) / 4), atol=1e-12)


def _runs_at_multiples(phase: np.ndarray) -> list[int]:
    on = np.isclose(np.mod(phase + 1e-12, np.pi), 0, atol=1e-9)
    runs, n = [], 0
    for v in on:
        if v:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    return runs


@settings(max_examples=60, deadline=None)
@given(half=st.integers(2, 150), eps=st.integers(0, 40))
def test_walking_holds_exactly_eps_ticks_and_has_period_T(half: int, eps: int) -> None:
    T = 2 * half
    ticks = 5 * (T + 2 * eps) + 3
    z, phase, counter = walking_drive(1.3, T, eps, ticks)
    runs = _runs_at_multiples(phase)
    # arrival tick plus ε held ticks at every multiple of π (the last run may be cut off)
    assert all(r == eps + 1 for r in runs[:-1]) and runs[0] == eps + 1
    assert counter.max() == eps
    # one full cycle: T advancing ticks plus two holds
    cycle = T + 2 * eps
    np.testing.assert_allclose(z[cycle: 2 * cycle], z[:cycle], atol=1e-9)
    assert np.all(np.abs(z) <= 1.3 + 1e-12)


@settings(max_examples=60, deadline=None)
@given(T=st.floats(8, 400), eps=st.integers(0, 30), A=st.floats(0.1, 3))
def test_walking_is_continuous(T: float, eps: int, A: float) -> None:
    z, _, _ = walking_drive(A, T, eps, 1500)
    slope = A * 2 / math.sqrt(3) * 2 * math.pi / T  # max |d/dφ sin³| = 2/√3
    assert np.max(np.abs(np.diff(z))) <= slope + 1e-12


def test_walking_without_stance_has_exact_period_for_odd_T() -> None:
    z, _, _ = walking_drive(1.0, 7, 0, 70)
    np.testing.assert_allclose(z[7:14], z[:7], atol=1e-12)
    np.testing.assert_allclose(z[:7], np.sin(2 * np.pi * np.arange(7) / 7) ** 3, atol=1e-12)


def test_walking_parameters_change_every_tick() -> None:
    amp = np.linspace(1.0, 0.0, 800)
    z, _, _ = walking_drive(amp, 100, 5, 800)
    assert abs(z[-50:]).max() < 0.07
    period = np.where(np.arange(800) < 400, 100.0, 50.0)
    _, phase, _ = walking_drive(1.0, period, 0, 800)
    np.testing.assert_allclose(np.diff(phase)[500:510], 2 * np.pi / 50)


def test_analysis_finds_drive_dimension_amplitude_period_and_lag() -> None:
    rate, f = 100.0, 2.0
    rng = np.random.default_rng(0)
    eps = []
    for _ in range(4):
        t = np.arange(3000) / rate
        z = rng.normal(0, 0.05, size=(3000, 5))
        z[:, 3] += 1.5 * np.sin(2 * np.pi * f * t) ** 3 + 0.2
        z[:, 1] += 0.8 * np.sin(2 * np.pi * f * t - np.pi / 2)
        z[:, 4] += 0.3 * np.sin(2 * np.pi * 5.5 * t)
        eps.append(z)
    a = analyse_drive(eps, rate)
    assert a.dim == 3 and a.secondary_dim == 1
    assert abs(a.frequency_hz - f) < 0.05 and abs(a.period_s - 0.5) < 0.02
    assert 1.35 < a.amplitude < 1.6 and abs(a.center - 0.2) < 0.02
    assert abs(a.secondary_lag_deg - 90) < 10
    t = np.arange(2000) / rate
    assert abs(phase_lag_deg(np.sin(2 * np.pi * f * t), np.sin(2 * np.pi * f * t - 1.0), f, rate)
               - math.degrees(1.0)) < 1


def test_analysis_flips_a_leading_secondary_so_it_lags() -> None:
    rate, f = 100.0, 2.0
    t = np.arange(3000) / rate
    rng = np.random.default_rng(1)
    z = rng.normal(0, 0.05, size=(3000, 3))
    z[:, 0] += np.sin(2 * np.pi * f * t) ** 3
    z[:, 2] += 0.7 * np.sin(2 * np.pi * f * t + np.pi / 2)  # leads the drive by 90°
    a = analyse_drive([z], rate)
    assert a.dim == 0 and a.secondary_dim == 2 and a.secondary_sign == -1
    assert abs(a.secondary_lag_deg - 90) < 10
    assert abs(phase_lag_deg(z[:, 0], a.secondary_sign * z[:, 2], f, rate) - 90) < 10
