"""Gait events from measured contact states: debouncing, touchdowns, lift-offs, step frequency."""

from __future__ import annotations

import numpy as np

#: Contact runs shorter than this (ticks, 20 ms at 400 Hz) are chatter, not steps.
MIN_RUN_TICKS = 8


def debounce(contact: np.ndarray, min_ticks: int) -> np.ndarray:
    """Contact states ``(T, F)`` with every run shorter than ``min_ticks`` (in or out of contact, not at
    either end) flipped to its neighbours' state, so single-tick chatter is neither a step nor a landing."""
    out = np.array(contact, dtype=bool, copy=True)
    for f in range(out.shape[1]):
        c = out[:, f]
        edges = np.flatnonzero(c[1:] != c[:-1]) + 1
        starts = np.concatenate([[0], edges])
        ends = np.concatenate([edges, [len(c)]])
        for a, b in zip(starts[1:-1], ends[1:-1], strict=True):
            if b - a < min_ticks:
                c[a:b] = c[a - 1]
    return out


def touchdowns(contact: np.ndarray, min_ticks: int = MIN_RUN_TICKS) -> list[np.ndarray]:
    """Ticks at which each foot lands, after :func:`debounce` with ``min_ticks``."""
    c = debounce(contact, min_ticks)
    return [np.flatnonzero(c[1:, f] & ~c[:-1, f]) + 1 for f in range(c.shape[1])]


def swings(contact: np.ndarray, min_ticks: int = MIN_RUN_TICKS) -> list[list[tuple[int, int]]]:
    """Per foot, the ``(lift-off, touchdown)`` tick pairs of its complete swings, after :func:`debounce`."""
    steps = debounce(contact, min_ticks)
    out = []
    for f in range(steps.shape[1]):
        c = steps[:, f]
        lifts = np.flatnonzero(~c[1:] & c[:-1]) + 1
        lands = np.flatnonzero(c[1:] & ~c[:-1]) + 1
        pairs = []
        for lo in lifts:
            hi = lands[lands > lo]
            if len(hi):
                pairs.append((int(lo), int(hi[0])))
        out.append(pairs)
    return out


def step_frequency(contact: np.ndarray, rate_hz: float, min_ticks: int = MIN_RUN_TICKS) -> float | None:
    """Steps per second per foot from first to last touchdown, averaged over the feet (None without two)."""
    freqs = [f for f in foot_step_frequencies(contact, rate_hz, min_ticks) if f is not None]
    return float(np.mean(freqs)) if freqs else None


def foot_step_frequencies(contact: np.ndarray, rate_hz: float, min_ticks: int = MIN_RUN_TICKS) -> list[float | None]:
    """Touchdowns per second of each foot from its first to its last touchdown (None without two)."""
    out: list[float | None] = []
    for t in touchdowns(contact, min_ticks):
        out.append((len(t) - 1) / ((t[-1] - t[0]) / rate_hz) if len(t) >= 2 else None)
    return out


def raw_touchdown_rate(contact: np.ndarray, rate_hz: float) -> float:
    """Touchdowns per second per foot of the undebounced contact states: chatter counts here."""
    c = np.asarray(contact, dtype=bool)
    if len(c) < 2:
        return 0.0
    lands = np.count_nonzero(c[1:] & ~c[:-1])
    return float(lands / c.shape[1] / ((len(c) - 1) / rate_hz))


def full_support_fraction(contact: np.ndarray, min_ticks: int = MIN_RUN_TICKS) -> float:
    """The fraction of ticks with every foot in contact, after :func:`debounce`."""
    c = debounce(contact, min_ticks)
    return float(c.all(axis=1).mean()) if len(c) else 0.0


def circular_mean_spread(angles: np.ndarray) -> tuple[float, float] | None:
    """Circular mean (rad, in [0, 2π)) and circular standard deviation √(−2 ln R) (rad) of angles; None if empty."""
    a = np.asarray(angles, dtype=np.float64)
    if a.size == 0:
        return None
    m = np.exp(1j * a).mean()
    r = min(1.0, float(abs(m)))
    spread = float(np.sqrt(-2.0 * np.log(r))) if r > 0 else float("inf")
    return float(np.angle(m) % (2 * np.pi)), spread
