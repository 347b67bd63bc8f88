"""Replay comparison: latents encoded again from a log against the latents the log carries."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import OscError


def compare_latents(ticks: np.ndarray, mu: np.ndarray, log_var: np.ndarray, logged: dict[str, np.ndarray],
                    period_ns: int) -> dict[str, Any]:
    """Max absolute differences between replayed and logged μ and log σ² at the logged stamps."""
    stamps = np.asarray(logged["stamp"], dtype=np.int64)
    if len(stamps) == 0:
        return {"compared": 0, "missing": 0, "max_abs_mu": None, "max_abs_log_var": None}
    t = stamps // period_ns
    pos = np.searchsorted(ticks, t)
    ok = (pos < len(ticks)) & (stamps % period_ns == 0)
    ok[ok] = ticks[pos[ok]] == t[ok]
    lmu = np.asarray(logged["mu"], dtype=np.float64)[ok]
    llv = np.asarray(logged["log_var"], dtype=np.float64)[ok]
    if lmu.shape[1:] != mu.shape[1:]:
        raise OscError(f"the log's latents have {lmu.shape[1]} dimensions, the model's {mu.shape[1]}")
    dmu = np.abs(mu[pos[ok]].astype(np.float64) - lmu)
    dlv = np.abs(log_var[pos[ok]].astype(np.float64) - llv)
    return {"compared": int(ok.sum()), "missing": int((~ok).sum()),
            "max_abs_mu": float(dmu.max()) if len(dmu) else None,
            "max_abs_log_var": float(dlv.max()) if len(dlv) else None}
