"""Eq. 1 history windows over datasets: specs, index arithmetic, stores and torch batches."""

from __future__ import annotations

from .build import build_store
from .featurizer import WindowFeaturizer
from .spec import WindowSpec, WindowSpecDict, load_spec, preset
from .store import Batch, DatasetRef, NormStats, Split, StoreInfo, WindowStore

__all__ = ["Batch", "DatasetRef", "NormStats", "Split", "StoreInfo", "WindowFeaturizer", "WindowSpec", "WindowSpecDict",
           "WindowStore", "build_store", "load_spec", "preset"]
