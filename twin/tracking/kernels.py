"""Compiled moment kernel (Numba): one pass over every ROI pixel of a batch of frames.

For each frame and ROI it accumulates M00, M10, M01 of B = [I > θ] (Eqs. 3.9–3.11), and
notes saturation and bright pixels on the ROI border — what :mod:`twin.tracking.centroid`
computes in NumPy. The pixel loop only adds into per-column accumulators (Σ_y B, Σ_y y·B,
max_y I), which vectorises; the moments come from those columns. Compiled on first use
(cached on disk).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=1)
def _kernel():
    import numba

    @numba.njit(parallel=True, cache=True, fastmath=False)
    def moments(frames, rois, threshold, saturation):  # pragma: no cover - compiled
        n = frames.shape[0]
        m = rois.shape[0]
        out = np.zeros((n, m, 3), np.float64)
        flags = np.zeros((n, m, 2), np.uint8)
        for i in numba.prange(n * m):
            f, r = i // m, i % m
            x0, y0, w, h = rois[r, 0], rois[r, 1], rois[r, 2], rois[r, 3]
            # Column-wise accumulation (no reductions inside the pixel loop, so it
            # vectorises): col[x] = Σ_y B, wcol[x] = Σ_y y·B, vmax[x] = max_y I.
            col = np.zeros(w, np.int32)
            wcol = np.zeros(w, np.int32)
            vmax = np.zeros(w, frames.dtype)
            for yy in range(h):
                row = frames[f, y0 + yy, x0 : x0 + w]
                for xx in range(w):
                    v = row[xx]
                    b = np.int32(v > threshold)
                    col[xx] += b
                    wcol[xx] += b * np.int32(yy)
                    vmax[xx] = max(vmax[xx], v)
            s00 = 0
            s10 = 0
            s01 = 0
            sat = 0
            for xx in range(w):
                s00 += col[xx]
                s10 += col[xx] * xx
                s01 += wcol[xx]
                if vmax[xx] >= saturation:
                    sat = 1
            edge = 1 if (col[0] > 0 or col[w - 1] > 0) else 0
            first = frames[f, y0, x0 : x0 + w]
            last = frames[f, y0 + h - 1, x0 : x0 + w]
            for xx in range(w):
                if first[xx] > threshold or last[xx] > threshold:
                    edge = 1
            out[f, r, 0] = s00
            out[f, r, 1] = s10
            out[f, r, 2] = s01
            flags[f, r, 0] = sat
            flags[f, r, 1] = edge
        return out, flags

    return moments


def batch_moments(frames: np.ndarray, rois: np.ndarray, threshold: float, saturation: int):
    """Moments (n, M, 3) and (saturated, at edge) flags (n, M, 2) of a frame batch.

    ``frames`` is (n, H, W) uint8/uint16 (a single frame as ``frame[None]``, a view),
    ``rois`` (M, 4) int64 rows (x0, y0, w, h); the work is split over frames × ROIs.
    Returns ``None`` when Numba is not installed (callers fall back to NumPy).
    """
    try:
        kernel = _kernel()
    except ImportError:
        return None
    frames = np.ascontiguousarray(frames)
    # compare in the pixels' own type: θ rounded down (I > θ ⇔ I > floor θ for integers)
    theta = frames.dtype.type(min(max(int(np.floor(threshold)), 0), np.iinfo(frames.dtype).max))
    return kernel(
        frames, np.ascontiguousarray(rois, dtype=np.int64), theta, frames.dtype.type(saturation)
    )
