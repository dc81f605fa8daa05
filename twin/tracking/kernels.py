"""Compiled moment kernel (Numba): one pass over every ROI pixel of a batch of frames.

For each frame and ROI it accumulates M00, M10, M01 of B = [I > θ] [Eqs. (3.9)–(3.11)], and
notes saturation and bright pixels on the ROI border — what :mod:`twin.tracking.centroid`
computes in NumPy. The pixel loop only adds into per-column accumulators (Σ_y B, Σ_y y·B,
max_y I), which vectorises; the moments come from those columns. Compiled on first use
(cached on disk).

For 8-bit frames and ROIs at most 255 rows high the column accumulators are 8- and 16-bit
(Σ_y B ≤ 255, Σ_y y·B ≤ 255·254/2 < 65536), so one AVX2 instruction handles 32 or 16
columns: 11,200 frames/s against 8,400 with 32-bit accumulators (bench_tracking), with
identical moments.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

#: Tallest ROI the narrow (8/16-bit accumulator) kernel handles.
NARROW_MAX_ROWS = 255


@lru_cache(maxsize=4)
def _kernel(narrow: bool = False, serial: bool = False):
    import numba

    col_t = np.uint8 if narrow else np.int32
    wcol_t = np.uint16 if narrow else np.int32

    # serial: no threading layer at all, the one a forked worker process may use (GNU
    # OpenMP refuses to run in a child forked after the parent started its threads)
    @numba.njit(parallel=not serial, cache=True, fastmath=False, boundscheck=False)
    def moments(frames, rois, threshold_dn, saturation):  # pragma: no cover - compiled
        # Numba's disk cache keys a closure on its code and its cells, not on the njit
        # options: naming `serial` here makes it a cell, so the serial and the parallel
        # kernel are cached apart (without it one would be loaded for the other)
        if serial:
            pass
        n = len(frames)  # a (n, H, W) array or a typed list of (H, W) frames
        m = rois.shape[0]
        out = np.zeros((n, m, 3), np.float64)
        flags = np.zeros((n, m, 2), np.uint8)
        for i in numba.prange(n * m):
            f, r = i // m, i % m
            fr = frames[f]
            x0, y0, w, h = rois[r, 0], rois[r, 1], rois[r, 2], rois[r, 3]
            # Column-wise accumulation (no reductions inside the pixel loop, so it
            # vectorises): col[x] = Σ_y B, wcol[x] = Σ_y y·B, vmax[x] = max_y I.
            col = np.zeros(w, col_t)
            wcol = np.zeros(w, wcol_t)
            vmax = np.zeros(w, fr.dtype)
            for yy in range(h):
                row = fr[y0 + yy, x0 : x0 + w]
                yv = wcol_t(yy)
                for xx in range(w):
                    v = row[xx]
                    b = col_t(v > threshold_dn)
                    col[xx] += b
                    wcol[xx] += wcol_t(b) * yv
                    vmax[xx] = max(vmax[xx], v)
            s00 = 0
            s10 = 0
            s01 = 0
            sat = 0
            for xx in range(w):
                c = np.int64(col[xx])
                s00 += c
                s10 += c * xx
                s01 += np.int64(wcol[xx])
                if vmax[xx] >= saturation:
                    sat = 1
            edge = 1 if (col[0] > 0 or col[w - 1] > 0) else 0
            first = fr[y0, x0 : x0 + w]
            last = fr[y0 + h - 1, x0 : x0 + w]
            for xx in range(w):
                if first[xx] > threshold_dn or last[xx] > threshold_dn:
                    edge = 1
            out[f, r, 0] = s00
            out[f, r, 1] = s10
            out[f, r, 2] = s01
            flags[f, r, 0] = sat
            flags[f, r, 1] = edge
        return out, flags

    return moments


def batch_moments(
    frames: np.ndarray,
    rois: np.ndarray,
    threshold_dn: float,
    saturation: int,
    *,
    serial: bool = False,
):
    """Binarised moments and flags of a batch of frames, by a compiled kernel.

    Parameters
    ----------
    frames : (n, H, W) ndarray or list of (H, W) ndarray
        uint8/uint16 frames of one type (a list is passed to the kernel as a Numba typed
        list: no stacking copy).
    rois : (M, 4) ndarray of int64
        Rows (x0, y0, w, h); the work is split over frames × ROIs.
    threshold_dn : float
        Binarisation level θ [Eq. (3.7)].
    saturation : int
        Level counted as saturated.
    serial : bool
        One thread, no threading layer (for forked worker processes).

    Returns
    -------
    moments : (n, M, 3) ndarray
        M00, M10, M01 [Eqs. (3.9)–(3.11)].
    flags : (n, M, 2) ndarray
        (saturated, at edge) counts; ``None`` instead of both when Numba is not installed
        (callers fall back to NumPy).
    """
    rois = np.ascontiguousarray(rois, dtype=np.int64)
    if isinstance(frames, list):
        dtype = frames[0].dtype
    else:
        frames = np.ascontiguousarray(frames)
        dtype = frames.dtype
    narrow = dtype == np.uint8 and int(rois[:, 3].max()) <= NARROW_MAX_ROWS
    try:
        kernel = _kernel(narrow, serial)
        from numba.typed import List
    except ImportError:
        return None
    if isinstance(frames, list):
        frames = List(np.ascontiguousarray(f) for f in frames)
    # compare in the pixels' own type: θ rounded down (I > θ ⇔ I > floor θ for integers)
    theta = dtype.type(min(max(int(np.floor(threshold_dn)), 0), np.iinfo(dtype).max))
    return kernel(frames, rois, theta, dtype.type(saturation))
