"""Compiled batch kernel for window stores whose features include the control-frame base pose.

A window's pose features depend on the window (they are relative to its oldest sample), so they
cannot be copied from a per-tick table. Written after a block copy they cost a second pass over
the batch, with scattered 36-byte stores into rows that have left the cache by then; this kernel
writes them as it copies each feature row. Windows lie at random places in tables far larger
than the caches, and the hardware prefetcher does not follow a jump from one to the next, so the
kernel prefetches the rows of the windows a little ahead of the one it copies.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: pose table row: (p − p_episode_start (3), first two columns of R (6))
POSE_WIDTH = 9
#: frame table row: (R row-major (9), (Rᵀp)ᵀ (3)), the tick as a control frame
FRAME_WIDTH = 12

_u64 = numba.uint64
#: floats per 64-byte cache line
_LINE = 16
#: how many windows ahead the kernel prefetches
_AHEAD = 2


@intrinsic
def _prefetch(typingctx: Any, arr: types.Array, index: types.Integer) -> tuple[Any, Callable[..., Any]]:
    """Hint the cache line holding ``arr.reshape(-1)[index]`` into the caches (LLVM's prefetch)."""

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: list[Any]) -> Any:
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]], wraparound=False)
        i8p, i32 = ir.PointerType(ir.IntType(8)), ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
                                            "llvm.prefetch.p0")
        # read, high temporal locality, data cache
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.void(arr, index), codegen


@numba.njit(nogil=True, boundscheck=False, inline="always", cache=True)
def _prefetch_rows(flat: np.ndarray, first: int, count: int) -> None:
    for i in range(first, first + count, _LINE):
        _prefetch(flat, i)


@numba.njit(nogil=True, boundscheck=False, inline="always", cache=True)
def _prefetch_window(tx: np.ndarray, ty: np.ndarray, pose: np.ndarray, frame: np.ndarray, s: int, history: int,
                     targets: int, fw: int, gw: int) -> None:
    """Prefetch every table row the window starting at row ``s`` reads."""
    _prefetch_rows(tx, s * fw, history * fw)
    _prefetch_rows(ty, (s + history - 1) * gw, targets * gw)
    _prefetch_rows(pose, s * POSE_WIDTH, (history + targets - 1) * POSE_WIDTH)
    _prefetch_rows(frame, s * FRAME_WIDTH, FRAME_WIDTH)


@numba.njit(nogil=True, boundscheck=False, inline="always", cache=True)
def _put(out: np.ndarray, at: int, col: int, value: float) -> None:
    if col >= 0:
        out[at + col] = value


@numba.njit(nogil=True, boundscheck=False, inline="always", cache=True)
def _rows(out: np.ndarray, at: int, width: int, count: int, table: np.ndarray, row: int, pose: np.ndarray,
          frame: np.ndarray, f0: int, cols: np.ndarray, mean: np.ndarray, inv: np.ndarray) -> None:
    """Copy ``count`` table rows from ``row`` to ``out[at:]`` and write each row's 9 pose features
    (``cols[q]`` is the column of feature q, −1 when the spec lacks it) relative to frame row ``f0``."""
    fb = f0 * FRAME_WIDTH
    # feature 3v+i = (Σ_a R0[a,i]·u_v[a] − [v = 0]·(R0ᵀp0)_i − mean)·inv, for u = (p, c0, c1)
    a00, a01, a02 = frame[fb + 0] * inv[0], frame[fb + 3] * inv[0], frame[fb + 6] * inv[0]
    a10, a11, a12 = frame[fb + 1] * inv[1], frame[fb + 4] * inv[1], frame[fb + 7] * inv[1]
    a20, a21, a22 = frame[fb + 2] * inv[2], frame[fb + 5] * inv[2], frame[fb + 8] * inv[2]
    b30, b31, b32 = frame[fb + 0] * inv[3], frame[fb + 3] * inv[3], frame[fb + 6] * inv[3]
    b40, b41, b42 = frame[fb + 1] * inv[4], frame[fb + 4] * inv[4], frame[fb + 7] * inv[4]
    b50, b51, b52 = frame[fb + 2] * inv[5], frame[fb + 5] * inv[5], frame[fb + 8] * inv[5]
    c60, c61, c62 = frame[fb + 0] * inv[6], frame[fb + 3] * inv[6], frame[fb + 6] * inv[6]
    c70, c71, c72 = frame[fb + 1] * inv[7], frame[fb + 4] * inv[7], frame[fb + 7] * inv[7]
    c80, c81, c82 = frame[fb + 2] * inv[8], frame[fb + 5] * inv[8], frame[fb + 8] * inv[8]
    z0 = -(mean[0] + frame[fb + 9]) * inv[0]
    z1 = -(mean[1] + frame[fb + 10]) * inv[1]
    z2 = -(mean[2] + frame[fb + 11]) * inv[2]
    z3, z4, z5 = -mean[3] * inv[3], -mean[4] * inv[4], -mean[5] * inv[5]
    z6, z7, z8 = -mean[6] * inv[6], -mean[7] * inv[7], -mean[8] * inv[8]
    k0, k1, k2, k3, k4 = cols[0], cols[1], cols[2], cols[3], cols[4]
    k5, k6, k7, k8 = cols[5], cols[6], cols[7], cols[8]
    w = _u64(width)
    # unsigned indices: no negative-index wrap-around checks, so the row copy vectorises
    src = _u64(row) * w
    dst = _u64(at)
    pb = _u64(row) * _u64(POSE_WIDTH)
    for _ in range(count):
        for i in range(w):
            out[dst + i] = table[src + i]
        q0, q1, q2 = pose[pb], pose[pb + 1], pose[pb + 2]
        q3, q4, q5 = pose[pb + 3], pose[pb + 4], pose[pb + 5]
        q6, q7, q8 = pose[pb + 6], pose[pb + 7], pose[pb + 8]
        d = numba.int64(dst)
        _put(out, d, k0, a00 * q0 + a01 * q1 + a02 * q2 + z0)
        _put(out, d, k1, a10 * q0 + a11 * q1 + a12 * q2 + z1)
        _put(out, d, k2, a20 * q0 + a21 * q1 + a22 * q2 + z2)
        _put(out, d, k3, b30 * q3 + b31 * q4 + b32 * q5 + z3)
        _put(out, d, k4, b40 * q3 + b41 * q4 + b42 * q5 + z4)
        _put(out, d, k5, b50 * q3 + b51 * q4 + b52 * q5 + z5)
        _put(out, d, k6, c60 * q6 + c61 * q7 + c62 * q8 + z6)
        _put(out, d, k7, c70 * q6 + c71 * q7 + c72 * q8 + z7)
        _put(out, d, k8, c80 * q6 + c81 * q7 + c82 * q8 + z8)
        dst += w
        src += w
        pb += _u64(POSE_WIDTH)


@numba.njit(nogil=True, boundscheck=False, cache=True)
def gather_posed(fx: np.ndarray, fy: np.ndarray, pose: np.ndarray, frame: np.ndarray, fc: np.ndarray,
                 actions: np.ndarray, start: np.ndarray, anchors: np.ndarray, history: int, targets: int,
                 contacts: int, x_cols: np.ndarray, x_mean: np.ndarray, x_inv: np.ndarray, y_cols: np.ndarray,
                 y_mean: np.ndarray, y_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x ``(B, history, Fx)``, y ``(B, targets, Fy)``, a ``(B, A)``, s ``(B, contacts, C)``) of the
    windows whose first feature row is ``start[b]`` and whose anchor tick is ``anchors[b]``: x from
    rows start … start+history−1 of ``fx``, y and s from rows start+history−1 … of ``fy`` and
    ``fc``, each pose feature relative to the pose of row ``start[b]``, a from ``actions[anchors]``.

    Tables are C-contiguous: ``fx``, ``fy`` (float32 feature rows), ``pose`` (rows, 9), ``frame``
    (rows, 12), ``fc`` (rows, C) bool, ``actions`` (ticks, A); the caller checks that every window
    lies inside them.
    """
    b_count = start.shape[0]
    fw, gw, cw, aw = fx.shape[1], fy.shape[1], fc.shape[1], actions.shape[1]
    x = np.empty((b_count, history, fw), np.float32)
    y = np.empty((b_count, targets, gw), np.float32)
    a = np.empty((b_count, aw), np.float32)
    c = np.empty((b_count, contacts, cw), np.bool_)
    xo, yo, ao, co = x.reshape(-1), y.reshape(-1), a.reshape(-1), c.reshape(-1)
    tx, ty, p, fr = fx.reshape(-1), fy.reshape(-1), pose.reshape(-1), frame.reshape(-1)
    tc, ta = fc.reshape(-1), actions.reshape(-1)
    for b in range(min(_AHEAD, b_count)):
        _prefetch_window(tx, ty, p, fr, start[b], history, targets, fw, gw)
    for b in range(b_count):
        s = start[b]
        if b + _AHEAD < b_count:
            # windows are scattered: start fetching a later one while this one is copied
            t = start[b + _AHEAD]
            _prefetch_window(tx, ty, p, fr, t, history, targets, fw, gw)
            if contacts * cw > 0:
                _prefetch(tc, (t + history - 1) * cw)
            if aw > 0:
                _prefetch(ta, anchors[b + _AHEAD] * aw)
        _rows(xo, b * history * fw, fw, history, tx, s, p, fr, s, x_cols, x_mean, x_inv)
        _rows(yo, b * targets * gw, gw, targets, ty, s + history - 1, p, fr, s, y_cols, y_mean, y_inv)
        for i in range(aw):
            ao[b * aw + i] = ta[anchors[b] * aw + i]
        first = (s + history - 1) * cw
        for i in range(contacts * cw):
            co[b * contacts * cw + i] = tc[first + i]
    return x, y, a, c
