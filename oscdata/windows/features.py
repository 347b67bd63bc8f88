"""Window features: how a spec's raw per-tick base columns become encoder inputs X_k and targets X_k^+.

:class:`FeaturePlan` computes the features of given windows directly (for statistics and live
loops), and builds per-tick feature tables (:class:`FeatureTables`) from which
:meth:`FeaturePlan.gather` assembles a training batch with one block copy per window and table
and, where the features include the control-frame base pose, the compiled kernel of
:mod:`.kernels`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OscError
from ..rotation import matrix_to_rot6d, quat_to_matrix
from .frames import to_control_frame
from .index import history_offsets, target_offsets
from .kernels import FRAME_WIDTH, POSE_WIDTH, gather_posed
from .spec import WindowSpec


class FeaturePlan:
    """How raw base columns become window features (copies, and control-frame pose transforms)."""

    def __init__(self, spec: WindowSpec, raw_fields: list[str]) -> None:
        self.spec = spec
        layout = spec.layout
        self.raw_slices = layout.slices(raw_fields)
        self.pose = layout.base_pose if spec.control_frame else None
        self.h_off = history_offsets(spec)
        self.t_off = target_offsets(spec)
        # one gather covering history and targets, which share the anchor tick k
        self.all_off = np.unique(np.concatenate([self.h_off, self.t_off]))
        self.h_pos = np.searchsorted(self.all_off, self.h_off)
        self.t_pos = np.searchsorted(self.all_off, self.t_off)
        self.in_width = sum(spec.feature_width(n) for n in spec.inputs)
        self.tgt_width = sum(spec.feature_width(n) for n in spec.targets)

    def _assemble(self, rows: np.ndarray, names: tuple[str, ...], width: int,
                  rel: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
        out = np.empty((*rows.shape[:2], width), dtype=np.float32)
        col = 0
        for n in names:
            if self.pose and rel is not None and n == self.pose[0]:
                out[..., col:col + 3] = rel[0]
                col += 3
            elif self.pose and rel is not None and n == self.pose[1]:
                out[..., col:col + 6] = rel[1]
                col += 6
            else:
                s = self.raw_slices[n]
                out[..., col:col + s.stop - s.start] = rows[..., s]
                col += s.stop - s.start
        return out

    def features(self, base: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised inputs ``(B, N, Fin)`` and targets ``(B, M+1, Ftgt)`` of the windows at ``anchors``
        (rows of ``base``, which holds the raw fields of :meth:`WindowSpec.raw_fields`)."""
        anchors = np.asarray(anchors, dtype=np.int64)
        rows = base[anchors[:, None] + self.all_off[None, :]]
        rel_h = rel_t = None
        if self.pose:
            p, q = self.raw_slices[self.pose[0]], self.raw_slices[self.pose[1]]
            # the control frame is the base pose at the oldest encoder sample, for inputs and targets
            rel_p, rel_r = to_control_frame(rows[..., p].astype(np.float64), rows[..., q].astype(np.float64))
            rel_h, rel_t = (rel_p[:, self.h_pos], rel_r[:, self.h_pos]), (rel_p[:, self.t_pos], rel_r[:, self.t_pos])
        x = self._assemble(rows[:, self.h_pos], self.spec.inputs, self.in_width, rel_h)
        y = self._assemble(rows[:, self.t_pos], self.spec.targets, self.tgt_width, rel_t)
        return x, y

    def _columns(self, names: tuple[str, ...]) -> tuple[list[tuple[slice, slice]], slice | None, slice | None]:
        """(destination, raw source) column pairs of the plain fields, and where the pose features go."""
        plain: list[tuple[slice, slice]] = []
        pos_dst = rot_dst = None
        col = 0
        for n in names:
            w = self.spec.feature_width(n)
            dst = slice(col, col + w)
            if self.pose and n == self.pose[0]:
                pos_dst = dst
            elif self.pose and n == self.pose[1]:
                rot_dst = dst
            else:
                plain.append((dst, self.raw_slices[n]))
            col += w
        return plain, pos_dst, rot_dst

    def tables(self, base: np.ndarray, actions: np.ndarray, contacts: np.ndarray, offsets: np.ndarray,
               x_mean: np.ndarray, x_std: np.ndarray, y_mean: np.ndarray, y_std: np.ndarray,
               a_mean: np.ndarray, a_std: np.ndarray) -> FeatureTables:
        """Per-tick feature rows, already normalised, laid out so that every window is contiguous.

        Plain fields are copied (and normalised) once per tick. Rows are stored grouped by tick
        modulo the stride r (all ticks ≡ 0, then ≡ 1, …), so the N history samples of a window, its
        M+1 targets and its J contact states are consecutive rows: a batch is one block copy per
        window and table. The control-frame pose depends on the window, so a pose table keeps each
        tick's position p (relative to its episode's first tick, for float32 precision) and the
        first two columns of its rotation matrix R, and a frame table (R, (Rᵀp)ᵀ) the tick as a
        control frame; :meth:`gather` turns the pose rows into the normalised R0ᵀ(p − p0) and the
        6-D rotation of R0ᵀR as it copies each feature row (:func:`kernels.gather_posed`).
        """
        x_plain, x_pos, x_rot = self._columns(self.spec.inputs)
        y_plain, y_pos, y_rot = self._columns(self.spec.targets)
        same = (self.spec.inputs == self.spec.targets and np.array_equal(x_mean, y_mean)
                and np.array_equal(x_std, y_std))
        r, total = self.spec.stride, len(base)
        per_residue = -(-total // r)
        rows_total = r * per_residue
        fx = _zeroed((rows_total, self.in_width), np.float32)
        fy = fx if same else _zeroed((rows_total, self.tgt_width), np.float32)
        fc = _zeroed((rows_total, contacts.shape[1]), bool)
        pose = _zeroed((rows_total, POSE_WIDTH), np.float32) if self.pose else None
        frame = _zeroed((rows_total, FRAME_WIDTH), np.float32) if self.pose else None
        chunk = 1 << 16
        for start in range(0, total, chunk):
            rows = np.asarray(base[start:start + chunk])
            ticks = np.arange(start, start + len(rows))
            dest = (ticks % r) * per_residue + ticks // r
            for out, plain, mean, std in ((fx, x_plain, x_mean, x_std), (fy, y_plain, y_mean, y_std)):
                block = np.empty((len(rows), out.shape[1]), dtype=np.float32)
                for dst, src in plain:
                    block[:, dst] = (rows[:, src] - mean[dst]) / std[dst]
                out[dest] = block
                if same:
                    break
            fc[dest] = contacts[start:start + len(rows)]
            if pose is not None and frame is not None:
                p, q = self.raw_slices[self.pose[0]], self.raw_slices[self.pose[1]]
                first = offsets[np.searchsorted(offsets, ticks, side="right") - 1]
                m = quat_to_matrix(rows[:, q].astype(np.float64))
                rel = rows[:, p].astype(np.float64) - np.asarray(base[first][:, p], dtype=np.float64)
                pose[dest] = np.concatenate([rel, matrix_to_rot6d(m)], axis=1)
                # as a control frame: (R row-major, (Rᵀp)ᵀ)
                frame[dest] = np.concatenate([m.reshape(len(rows), 9), np.einsum("ti,tij->tj", rel, m)], axis=1)
        act = ((np.asarray(actions, dtype=np.float64) - a_mean) / a_std).astype(np.float32)
        return FeatureTables(
            stride=r, per_residue=per_residue, history=self.spec.history, targets=self.spec.horizon + 1,
            contacts=self.spec.contact_horizon, x_rows=fx, y_rows=fy, contact_rows=fc,
            x=_windows(fx, self.spec.history), y=_windows(fy, self.spec.horizon + 1),
            contact=_windows(fc, self.spec.contact_horizon) if self.spec.contact_horizon else None,
            action=act, contact_width=contacts.shape[1], pose=pose, frame=frame,
            x_pose=_PoseColumns.of(x_mean, x_std, x_pos, x_rot), y_pose=_PoseColumns.of(y_mean, y_std, y_pos, y_rot))

    def gather(self, tables: FeatureTables,
               anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, action, contact) of the windows at ``anchors`` from :meth:`tables`."""
        n = tables.history
        quotient, residue = np.divmod(anchors - self.spec.past_ticks, tables.stride)
        start = residue * tables.per_residue + quotient
        # window rows run from start to start + N − 1 + max(M + 1, J); outside the tables is not a window
        future_rows = max(tables.targets, tables.contacts)
        if len(start) and (quotient.min() < 0 or quotient.max() + n - 1 + future_rows > tables.per_residue
                           or anchors.max() >= len(tables.action)):
            raise OscError("an anchor is outside the store's ticks (use anchors from `anchors` or `split`)")
        if tables.pose is not None and tables.frame is not None:
            xp, yp = tables.x_pose, tables.y_pose
            return gather_posed(tables.x_rows, tables.y_rows, tables.pose, tables.frame, tables.contact_rows,
                                tables.action, start, anchors, n, tables.targets, tables.contacts,
                                xp.cols, xp.mean, xp.inv, yp.cols, yp.mean, yp.inv)
        act = np.take(tables.action, anchors, axis=0)
        contact = tables.contact[start + (n - 1)] if tables.contact is not None else \
            np.zeros((len(anchors), 0, tables.contact_width), dtype=bool)
        return tables.x[start], tables.y[start + (n - 1)], act, contact


def _zeroed(shape: tuple[int, int], dtype: type) -> np.ndarray:
    """A zero-filled table. ``np.empty`` + fill, not ``np.zeros``: numpy advises transparent huge
    pages for large ``empty`` buffers but not for ``zeros`` (calloc), and with 4 KiB pages the random
    window reads of :meth:`FeaturePlan.gather` miss the TLB far more often (gathers about 15 % slower)."""
    table = np.empty(shape, dtype=dtype)
    table.fill(0)
    return table


def _windows(table: np.ndarray, length: int) -> np.ndarray:
    """Read-only view ``(rows - length + 1, length, F)`` of a table: window i is rows i … i+length-1."""
    rows, width = table.shape
    step = table.strides[0]
    return np.lib.stride_tricks.as_strided(table, (rows - length + 1, length, width), (step, step, table.strides[1]),
                                           writeable=False)


@dataclass
class _PoseColumns:
    """Where the 9 control-frame pose features (p, then the 6-D rotation) go in a feature row
    (column, or −1 where the spec lacks the field), and their normalisation."""

    mean: np.ndarray
    inv: np.ndarray
    cols: np.ndarray

    @classmethod
    def of(cls, mean: np.ndarray, std: np.ndarray, pos: slice | None, rot: slice | None) -> _PoseColumns:
        m, sd, cols = np.zeros(9, np.float32), np.ones(9, np.float32), np.full(9, -1, np.int64)
        for d, s in ((pos, slice(0, 3)), (rot, slice(3, 9))):
            if d is not None:
                m[s], sd[s], cols[s] = mean[d], std[d], np.arange(d.start, d.stop)
        return cls(m, (1.0 / sd).astype(np.float32), cols)


@dataclass
class FeatureTables:
    """The per-tick tables of one normalisation (see :meth:`FeaturePlan.tables`), with window views."""

    stride: int
    per_residue: int
    history: int
    targets: int
    contacts: int
    x_rows: np.ndarray
    y_rows: np.ndarray
    contact_rows: np.ndarray
    x: np.ndarray
    y: np.ndarray
    contact: np.ndarray | None
    action: np.ndarray
    contact_width: int
    pose: np.ndarray | None
    frame: np.ndarray | None
    x_pose: _PoseColumns
    y_pose: _PoseColumns


