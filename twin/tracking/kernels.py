"""Compiled moment kernel (Numba): one pass over every ROI pixel of a batch of frames.

For each frame and ROI it accumulates M00, M10, M01 of B = [I > θ] (Eqs. 3.9–3.11), and
notes saturation and bright pixels on the ROI border — what :mod:`twin.tracking.centroid`
computes in NumPy, without temporaries. Compiled on first use (cached on disk).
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
            s00 = 0
            s10 = 0
            s01 = 0
            edge = 0
            vmax = frames.dtype.type(0)
            for yy in range(h):
                row = frames[f, y0 + yy, x0 : x0 + w]
                c = np.int32(0)
                cx = np.int32(0)
                for xx in range(w):
                    v = row[xx]
                    b = np.int32(v > threshold)
                    c += b
                    cx += b * np.int32(xx)
                    vmax = max(vmax, v)
                s00 += c
                s10 += cx
                s01 += c * yy
                if c > 0 and (yy == 0 or yy == h - 1):
                    edge = 1
                if row[0] > threshold or row[w - 1] > threshold:
                    edge = 1
            sat = 1 if vmax >= saturation else 0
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
