"""Windows outside a store: Eq. 1 features of raw per-tick rows, as a live control loop or a replay sees them."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import OscError
from ..layout import Episode
from .features import FeaturePlan
from .spec import WindowSpec


class WindowFeaturizer:
    """Eq. 1 windows from raw per-tick rows, for live control loops and replays of logged runs.

    Rows are the layout fields a spec needs, flattened and concatenated in layout order
    (:attr:`raw_fields`, float32), exactly as a window store's base array holds them; the
    features are computed the way store statistics are, so a live loop and a replay of its log
    produce identical windows.
    """

    def __init__(self, spec: WindowSpec) -> None:
        spec.validate()
        self.spec = spec
        self.raw_fields = spec.raw_fields()
        self.width = spec.layout.width(self.raw_fields)
        self._plan = FeaturePlan(spec, self.raw_fields)

    def rows(self, episode: Episode) -> np.ndarray:
        """The raw rows ``(T, width)`` of an episode."""
        return episode.flat(self.raw_fields)

    def rows_of(self, fields: Mapping[str, np.ndarray]) -> np.ndarray:
        """Raw rows ``(..., width)`` from field values with any leading shape (float32, as a logged
        episode stores them); an :class:`OscError` names the fields the spec needs but ``fields`` lacks."""
        missing = [n for n in self.raw_fields if n not in fields]
        if missing:
            raise OscError(f"the window spec needs field(s) {', '.join(missing)}, which the states lack")
        parts = []
        for n in self.raw_fields:
            v = np.asarray(fields[n], dtype=np.float32)
            shape = self.spec.layout.field(n).shape
            parts.append(v.reshape(*v.shape[:v.ndim - len(shape)], -1))
        return np.concatenate(parts, axis=-1)

    def resting_inputs(self, rows: np.ndarray) -> np.ndarray:
        """Encoder inputs ``(n, N, Fin)`` of states held still: each raw row ``(n, width)`` repeated
        over the whole history (the encoding of a resting state, e.g. a reach's start or goal)."""
        rows = np.asarray(rows, dtype=np.float32).reshape(-1, self.width)
        span = self.spec.past_ticks + 1
        base = np.repeat(rows, span, axis=0)
        return self.inputs(base, np.arange(len(rows)) * span + self.spec.past_ticks)

    def features(self, base: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised encoder inputs ``(B, N, Fin)`` and targets ``(B, M+1, Ftgt)`` at ``anchors``.

        ``base`` holds raw rows; every anchor needs r(N-1) rows before it and the target horizon
        after it (for encoder inputs alone, pass rows up to the anchor and ignore the targets).
        """
        return self._plan.features(base, np.asarray(anchors, dtype=np.int64))

    def inputs(self, base: np.ndarray, anchors: np.ndarray) -> np.ndarray:
        """Encoder inputs only ``(B, N, Fin)``: rows after the anchors are not needed."""
        anchors = np.asarray(anchors, dtype=np.int64)
        need = int(anchors.max()) + self.spec.future_ticks + 1 if len(anchors) else 0
        if need > len(base):
            base = np.concatenate([base, np.repeat(base[-1:], need - len(base), axis=0)])
        return self._plan.features(base, anchors)[0]
