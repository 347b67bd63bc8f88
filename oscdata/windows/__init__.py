"""Eq. 1 history windows over datasets: specs, index arithmetic, stores and torch batches."""

from __future__ import annotations

from .spec import WindowSpec, load_spec, preset
from .store import Batch, WindowFeaturizer, WindowStore, build_store

__all__ = ["Batch", "WindowFeaturizer", "WindowSpec", "WindowStore", "build_store", "load_spec", "preset"]
