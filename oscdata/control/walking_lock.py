"""The gait-locked component of a latent space, for locking the whole latent cycle to the walking drive.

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

import numpy as np

from ..errors import OscError

#: Phases tried when reading the gait phase off a latent.
GRID = 128
#: What the gait cycle scales about.
CENTRES = ("mean", "support")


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
             centre: str = "mean") -> np.ndarray:
        """``mu`` with its gait component moved to phase ``psi`` at ``scale`` times the natural size.

        The cycle scales about ``centre`` (``mean`` or ``support``, see the module docstring);
        ``feedback`` weighs what is left of μ once its gait component is removed (1: all of it,
        0: none, the latent is the cycle's centre plus the drive's component).
        """
        if centre not in CENTRES:
            raise OscError(f"gait lock centre must be one of {', '.join(CENTRES)}, got {centre!r}")
        psi_enc, rho = self.encoded_phase(mu)
        rest = np.asarray(mu, dtype=np.float64) - self.mean - self.at(psi_enc, rho)
        if centre == "mean":
            return self.mean + feedback * rest + self.at(psi, scale)
        c = self.support()
        return self.mean + c + feedback * rest + scale * (self.at(psi) - c)

    def to_dict(self) -> dict[str, object]:
        """Plain data (for ``run.json``)."""
        return {"mean": self.mean.tolist(), "coef": self.coef.tolist(), "harmonics": self.harmonics}
