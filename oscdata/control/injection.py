"""Injecting the walking drive into a latent: the drive dimension overwritten (Eq. 6), optionally with the
whole latent cycle locked to the drive's phase.

:class:`Injection` names the two modes. ``dim`` is the paper's: the drive dimension of μ is
overwritten with the drive value, the others keep what the encoder made of the robot's state.
``lock`` first moves the gait-locked component of the latent (:class:`GaitComponent`) to the
drive's phase.

In a latent space where the gait oscillation is spread over many dimensions (an entangled one,
small β), overwriting one dimension leaves the others to follow the robot's own phase and size,
and the drive only partly sets the gait. :class:`GaitComponent` describes the oscillation as a
function of the drive phase ψ: ``z(ψ) ≈ mean + Σ_h a_h sin(hψ) + b_h cos(hψ)``, fitted to encoded
latents of a gait whose phase is known (ψ is the phase of the drive dimension's fundamental, the
phase of Eq. 6's sin³). Locking replaces the component at the encoded phase with the component at
the drive's phase, scaled by the drive's relative amplitude; what is left of μ (command, speed,
disturbances) is kept.

The cycle scales about a centre: its mean, or (``centre="support"``) its full-support latent,
the midpoint of the cycle at ψ = 0 and ψ = π, where the drive's sin³ crosses its centre and all
four feet are down. About the full-support centre a drive of amplitude 0 holds a four-foot
stance, which is what a smaller and smaller step converges to; about the mean it holds the
average of the cycle, which for a trot is a pose halfway through the swing of one diagonal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..errors import ConfigError, OscError, choice

#: Phases tried when reading the gait phase off a latent.
GRID = 128


class Injection(StrEnum):
    """How the drive enters the latent."""

    #: overwrite the drive dimension only (Eq. 6)
    DIM = "dim"
    #: also move the gait component of every other dimension to the drive's phase
    LOCK = "lock"


class LockCentre(StrEnum):
    """What the locked gait cycle scales about."""

    MEAN = "mean"
    #: the full-support latent, the midpoint of the cycle at ψ = 0 and ψ = π
    SUPPORT = "support"


@dataclass(frozen=True)
class InjectionConfig:
    """The injection mode and, for ``lock``, how the gait component is fitted and scaled."""

    mode: Injection = Injection.LOCK
    #: Fourier harmonics of the fitted gait cycle
    lock_harmonics: int = 3
    #: natural periods of the warm-up the gait component is fitted on
    lock_cycles: float = 3.0
    #: below this relative amplitude the encoder's non-gait feedback fades out with the drive, so a
    #: drive at zero holds the gait's full-support latent (the robot stands) instead of latents of a
    #: robot standing still, which the training data of a trotting expert never showed; with the
    #: default the feedback scales with the drive's amplitude below the natural one (a shrinking
    #: cycle is not swamped by the deviations of a gait it no longer drives)
    lock_fade: float = 1.0
    lock_centre: LockCentre = LockCentre.SUPPORT

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", choice(Injection, self.mode, "injection"))
        object.__setattr__(self, "lock_centre", choice(LockCentre, self.lock_centre, "lock centre"))
        if self.lock_harmonics < 1 or not self.lock_cycles > 0 or self.lock_fade < 0:
            raise ConfigError("gait lock settings", (self.lock_harmonics, self.lock_cycles, self.lock_fade),
                              "harmonics >= 1, cycles > 0 and fade >= 0")

    def fit_cycles(self) -> float:
        """Natural periods of the warm-up the hand-over fits: the gait component's, or one for the phase."""
        return self.lock_cycles if self.mode is Injection.LOCK else 1.0

    def feedback(self, rel: float) -> float:
        """The weight of the encoder's non-gait feedback at relative drive amplitude ``rel``."""
        return min(1.0, rel / self.lock_fade) if self.lock_fade > 0 else 1.0


def phase_features(psi: np.ndarray | float, harmonics: int) -> np.ndarray:
    """``(…, 2H)`` rows sin ψ, cos ψ, sin 2ψ, cos 2ψ, …"""
    psi = np.asarray(psi, dtype=np.float64)
    h = np.arange(1, harmonics + 1, dtype=np.float64)
    ang = psi[..., None] * h
    out = np.empty((*psi.shape, 2 * harmonics))
    out[..., 0::2] = np.sin(ang)
    out[..., 1::2] = np.cos(ang)
    return out


@dataclass(frozen=True)
class GaitComponent:
    """``mean`` (D,) and ``coef`` (2H, D) of the latent cycle as a Fourier series in the drive phase."""

    mean: np.ndarray
    coef: np.ndarray
    harmonics: int

    @classmethod
    def fit(cls, latents: np.ndarray, psi: np.ndarray, harmonics: int = 3) -> GaitComponent:
        """Least-squares fit to latents ``(T, D)`` at drive phases ``psi`` ``(T,)``."""
        z = np.asarray(latents, dtype=np.float64)
        if z.ndim != 2 or len(z) != len(psi):
            raise OscError(f"gait component fit needs latents (T, D) and T phases, got {z.shape} and {len(psi)}")
        if harmonics < 1 or len(z) < 2 * harmonics + 2:
            raise OscError(f"gait component fit needs at least {2 * harmonics + 2} samples, got {len(z)}")
        basis = np.concatenate([phase_features(psi, harmonics), np.ones((len(z), 1))], axis=1)
        sol, *_ = np.linalg.lstsq(basis, z, rcond=None)
        return cls(mean=sol[-1], coef=sol[:-1], harmonics=harmonics)

    def at(self, psi: float, scale: float = 1.0) -> np.ndarray:
        """The oscillating part (without the mean) at phase ``psi``, ``scale`` times the natural size."""
        return scale * (phase_features(psi, self.harmonics) @ self.coef)

    def encoded_phase(self, mu: np.ndarray) -> tuple[float, float]:
        """(ψ, relative size ρ) that best explain a latent as ``mean + ρ·(cycle at ψ)``.

        Least squares over ψ on a grid of ``GRID`` phases (ρ solved in closed form at each), refined
        by a parabola through the best grid point and its neighbours.
        """
        r = np.asarray(mu, dtype=np.float64) - self.mean
        table = self._grid()  # (G, D): the cycle at each grid phase
        dots = table @ r
        norms = np.einsum("gd,gd->g", table, table)
        rho = np.maximum(dots / norms, 0.0)
        err = r @ r - 2 * rho * dots + rho * rho * norms
        g = int(np.argmin(err))
        n = len(err)
        a, b, c = err[(g - 1) % n], err[g], err[(g + 1) % n]
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom > 0 else 0.0
        psi = (g + shift) * 2 * math.pi / n
        cyc = self.at(psi)
        rho_best = max(float(cyc @ r / (cyc @ cyc)), 0.0) if cyc @ cyc > 0 else 0.0
        return float(psi % (2 * math.pi)), rho_best

    def _grid(self) -> np.ndarray:
        cached = self.__dict__.get("_grid_table")
        if cached is None:
            psi = np.arange(GRID) * 2 * math.pi / GRID
            cached = phase_features(psi, self.harmonics) @ self.coef
            object.__setattr__(self, "_grid_table", cached)
        return cached

    def support(self) -> np.ndarray:
        """The oscillating part at full support: the midpoint of the cycle at ψ = 0 and ψ = π."""
        return 0.5 * (self.at(0.0) + self.at(math.pi))

    def lock(self, mu: np.ndarray, psi: float, scale: float, feedback: float = 1.0,
             centre: LockCentre | str = LockCentre.MEAN) -> np.ndarray:
        """``mu`` with its gait component moved to phase ``psi`` at ``scale`` times the natural size.

        The cycle scales about ``centre`` (``mean`` or ``support``, see the module docstring);
        ``feedback`` weighs what is left of μ once its gait component is removed (1: all of it,
        0: none, the latent is the cycle's centre plus the drive's component).
        """
        centre = choice(LockCentre, centre, "gait lock centre")
        psi_enc, rho = self.encoded_phase(mu)
        rest = np.asarray(mu, dtype=np.float64) - self.mean - self.at(psi_enc, rho)
        if centre is LockCentre.MEAN:
            return self.mean + feedback * rest + self.at(psi, scale)
        c = self.support()
        return self.mean + c + feedback * rest + scale * (self.at(psi) - c)

    def to_dict(self) -> dict[str, object]:
        """Plain data (for ``run.json``)."""
        return {"mean": self.mean.tolist(), "coef": self.coef.tolist(), "harmonics": self.harmonics}


def inject(mu: np.ndarray, dim: int, value: float, lock: GaitComponent | None = None, *, psi: float = 0.0,
           rel: float = 1.0, config: InjectionConfig | None = None) -> np.ndarray:
    """The latent to decode (float32): ``mu`` with dimension ``dim`` overwritten by the drive ``value``;
    with a fitted ``lock`` its gait component first moved to the drive phase ``psi`` at relative
    amplitude ``rel`` (see :class:`InjectionConfig`)."""
    if lock is None:
        z = mu.copy()
    else:
        cfg = config or InjectionConfig()
        z = lock.lock(mu, psi, rel, cfg.feedback(rel), cfg.lock_centre).astype(np.float32)
    z[dim] = value
    return z
