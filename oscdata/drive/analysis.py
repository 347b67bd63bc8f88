"""Drive-dimension analysis: which latent dimension oscillates with the gait, how strongly, how fast."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import signal

from ..errors import OscError


@dataclass(frozen=True)
class DriveAnalysis:
    """What the encoded training data says about the walking drive (stored in the model's config.json)."""

    dim: int
    frequency_hz: float
    period_s: float
    amplitude: float
    center: float
    secondary_dim: int
    secondary_lag_deg: float
    power_at_gait: list[float]
    sample_rate_hz: float
    #: the secondary signal is ``secondary_sign · z[secondary_dim]`` (a latent's sign is arbitrary)
    secondary_sign: int = 1

    def period_ticks(self, rate_hz: float) -> float:
        """The natural period in ticks of a loop running at ``rate_hz``."""
        return self.period_s * rate_hz

    def to_dict(self) -> dict[str, object]:
        """Plain data."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, object]) -> DriveAnalysis:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)  # type: ignore[arg-type]


def _segments(latents: Sequence[np.ndarray], nperseg: int) -> list[np.ndarray]:
    out = [np.asarray(z, dtype=np.float64) for z in latents if len(z) >= nperseg]
    if not out:
        longest = max((len(z) for z in latents), default=0)
        raise OscError(f"drive analysis needs latent trajectories of at least {nperseg} samples, longest is {longest}")
    return [z - z.mean(axis=0) for z in out]


def analyse_drive(latents: Sequence[np.ndarray], sample_rate_hz: float, *, band_hz: tuple[float, float] = (0.5, 8.0),
                  window_s: float = 4.0) -> DriveAnalysis:
    """Find the drive dimension from latent trajectories (one ``(T_i, D)`` array per episode).

    The gait frequency is the strongest spectral peak (Welch, averaged over episodes) within
    ``band_hz`` over all dimensions; the drive dimension is the one with the most power there;
    its natural amplitude is that of the A·sin³ wave with the same fundamental at the gait frequency
    (sin³ = (3 sin − sin 3·)/4, so A = 4/3 of the fundamental amplitude, measured per window so slow
    drifts from changing commands do not count), and its period 1/f. The secondary
    dimension is the one whose cross-spectrum with the drive at the gait frequency is strongest
    in quadrature (|P_xy|·|sin(lag)|). A latent dimension's sign is arbitrary, so the secondary
    signal is that dimension times ``secondary_sign``, chosen so that it lags the drive; the lag
    (in (0°, 180°)) is reported in degrees.
    """
    nperseg = int(round(window_s * sample_rate_hz))
    segs = _segments(latents, nperseg)
    dims = segs[0].shape[1]
    if dims < 2:
        raise OscError("drive analysis needs a latent space of at least 2 dimensions")
    weights = np.array([len(s) for s in segs], dtype=np.float64)
    psd = None
    for s, w in zip(segs, weights, strict=True):
        f, p = signal.welch(s, fs=sample_rate_hz, nperseg=nperseg, axis=0)
        psd = p * w if psd is None else psd + p * w
    psd /= weights.sum()
    band = (f >= band_hz[0]) & (f <= band_hz[1])
    if not band.any():
        raise OscError(f"no frequency bin inside {band_hz} Hz at {sample_rate_hz} Hz sampling")
    idx_band = np.flatnonzero(band)
    peak = idx_band[np.argmax(psd[idx_band].max(axis=1))]
    dim = int(np.argmax(psd[peak]))
    # parabolic interpolation of the peak bin for a period finer than the bin width
    freq = float(f[peak])
    if 0 < peak < len(f) - 1:
        a, b, c = np.log(psd[peak - 1:peak + 2, dim] + 1e-30)
        denom = a - 2 * b + c
        if denom != 0:
            freq += float(0.5 * (a - c) / denom) * float(f[1] - f[0])
    amplitude = _sin3_amplitude([s[:, dim] for s in segs], freq, sample_rate_hz, nperseg)
    center = float(np.mean(np.concatenate([np.asarray(z)[:, dim] for z in latents])))
    best, best_score, best_lag = -1, -1.0, 0.0
    for d in range(dims):
        if d == dim:
            continue
        pxy = 0j
        for s, w in zip(segs, weights, strict=True):
            _, c = signal.csd(s[:, dim], s[:, d], fs=sample_rate_hz, nperseg=nperseg)
            pxy += c[peak] * w
        lag = float(-np.angle(pxy))
        score = abs(pxy) * abs(np.sin(lag))
        if score > best_score:
            best, best_score, best_lag = d, score, lag
    sign = 1 if best_lag >= 0 else -1
    lag = best_lag if sign > 0 else best_lag + np.pi
    return DriveAnalysis(dim=dim, frequency_hz=freq, period_s=1.0 / freq, amplitude=amplitude,
                         center=center, secondary_dim=best, secondary_lag_deg=float(np.degrees(lag)),
                         secondary_sign=sign,
                         power_at_gait=[float(v) for v in psd[peak]], sample_rate_hz=float(sample_rate_hz))


def fundamental(x: np.ndarray, frequency_hz: float, sample_rate_hz: float) -> complex:
    """Projection of ``x`` (mean removed) on e^{-iωt} at ``frequency_hz``: 2|·|/len(x) is the amplitude
    of its component at that frequency, the angle its phase."""
    x = np.asarray(x, dtype=np.float64)
    t = np.arange(len(x)) / sample_rate_hz
    return complex(np.dot(x - x.mean(), np.exp(-2j * np.pi * frequency_hz * t)))


def _sin3_amplitude(series: list[np.ndarray], freq: float, rate: float, window: int) -> float:
    """4/3 of the mean fundamental amplitude at ``freq`` over consecutive windows of ``window`` samples."""
    amps = [2.0 * abs(fundamental(x[start:start + window], freq, rate)) / window
            for x in series for start in range(0, len(x) - window + 1, window)]
    return float(4.0 / 3.0 * np.mean(amps))


def phase_lag_deg(x: np.ndarray, y: np.ndarray, frequency_hz: float, sample_rate_hz: float) -> float:
    """How many degrees ``y`` lags ``x`` at ``frequency_hz`` (projection on e^{-iωt}), in (-180, 180]."""
    px, py = fundamental(x, frequency_hz, sample_rate_hz), fundamental(y, frequency_hz, sample_rate_hz)
    return float(np.degrees(np.angle(px / py)))
