"""Tracking benchmark: centroids of 18 markers (150×150 ROIs) on 752×2048 8-bit frames.

Run: ``.venv/bin/python benchmarks/bench_tracking.py``. Baseline measured in the same run:
a plain loop of ``cv2.threshold`` + ``cv2.moments`` per ROI. The frames are synthetic
blurred disks at the dual-side scene's ROI positions (rendering is not what is timed).
``centroid_kernel`` is the compiled moment pass alone (frames already in memory);
``track_18_markers`` the whole :func:`twin.tracking.track.track` (stacking, flags, NaN).
DIC: 8 subsets on 1080p against integer ZNCC and pyramidal Lucas–Kanade; a grid of 80
subsets on a small frame against the same DIC with a B-spline window per step.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
from _timing import best_of

from twin.scene import load_scene
from twin.tracking.kernels import batch_moments
from twin.tracking.rois import rois_from_scene
from twin.tracking.track import track


def frames(n: int) -> list[tuple[int, np.ndarray]]:
    rois = rois_from_scene(load_scene("dual_side_truss"), size_px=150)
    base = np.full((2048, 752), 2, np.uint8)
    yy, xx = np.mgrid[:150, :150]
    disk = (np.clip((40 - np.hypot(xx - 75, yy - 75)) / 6, 0, 1) * 118 + 2).astype(np.uint8)
    for r in rois:
        base[r.y0 : r.y0 + 150, r.x0 : r.x0 + 150] = np.maximum(
            base[r.y0 : r.y0 + 150, r.x0 : r.x0 + 150], disk
        )
    return [(k, np.roll(base, k % 3, axis=0)) for k in range(n)], rois


def main() -> None:
    data, rois = frames(400)
    t0 = time.perf_counter()
    for _, f in data:
        for r in rois:
            _, b = cv2.threshold(f[r.y0 : r.y0 + 150, r.x0 : r.x0 + 150], 10, 1, cv2.THRESH_BINARY)
            m = cv2.moments(b, binaryImage=True)
            _ = m["m10"] / m["m00"], m["m01"] / m["m00"]
    base_fps = len(data) / (time.perf_counter() - t0)
    track(iter(data[:64]), rois)  # warm-up (compiles the kernel)
    stack = np.stack([f for _, f in data])
    table = np.array([[r.x0, r.y0, r.width, r.height] for r in rois])
    batch_moments(stack, table, 10, 255)
    k_fps = len(data) / best_of(lambda: batch_moments(stack, table, 10, 255), 5)
    fps = len(data) / best_of(lambda: track(iter(data), rois, chunk=128), 5)
    read_fps = len(data) / best_of(lambda: _read_rois(stack, table), 5)
    print(
        f"centroid_kernel: {k_fps:.0f} frames/s (baseline: {base_fps:.0f}, ratio: "
        f"{k_fps / base_fps:.2f}x; target 10000)"
    )
    print(
        f"track_18_markers: {fps:.0f} frames/s (baseline: {base_fps:.0f}, ratio: "
        f"{fps / base_fps:.2f}x)"
    )
    print(
        f"centroid_kernel_vs_reading_the_roi_bytes: {k_fps:.0f} frames/s (baseline: a compiled "
        f"pass that only sums the same ROI bytes, {read_fps:.0f} frames/s, ratio: "
        f"{k_fps / read_fps:.2f}x; target within 1/2.5)"
    )
    dic_benchmark()
    dic_grid_benchmark()


def _read_rois(stack: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Memory baseline: read every ROI byte once (parallel, compiled) and sum it."""
    return _read_kernel()(stack, table)


def _read_kernel():
    import numba

    @numba.njit(parallel=True, cache=True, boundscheck=False)
    def read(frames, rois):  # pragma: no cover - compiled
        n, m = frames.shape[0], rois.shape[0]
        out = np.zeros((n, m), np.int64)
        for i in numba.prange(n * m):
            f, r = i // m, i % m
            x0, y0, w, h = rois[r, 0], rois[r, 1], rois[r, 2], rois[r, 3]
            s = 0
            for yy in range(h):
                row = frames[f, y0 + yy, x0 : x0 + w]
                for xx in range(w):
                    s += row[xx]
            out[f, r] = s
        return out

    return read


def dic_benchmark() -> None:
    """8 facets of 40 px on 1920×1080 frames (ch. 4), against integer ZNCC alone."""
    from twin.render.frames import fourier_shift
    from twin.render.geometry import speckle_pattern
    from twin.tracking.dic import dic_displacements
    from twin.tracking.facets import Facet

    rng = np.random.default_rng(0)
    frame = np.full((1080, 1920), 40, np.float32)
    facets = []
    for i in range(8):
        x, y = 300 + 160 * i, 400 + 20 * i
        patch = cv2.resize(speckle_pattern(128, seed=i), (48, 48), interpolation=cv2.INTER_AREA)
        frame[y : y + 48, x : x + 48] = patch * 220
        facets.append(Facet(i, x + 4, y + 4, 40))
    frames = []
    for k in range(120):
        # each target (with 24 px of its flat surround) moved by an exact band-limited
        # shift: an interpolation kernel neither tracker uses
        moved = frame.copy()
        for i in range(8):
            x, y = 300 + 160 * i - 24, 400 + 20 * i - 24
            crop = frame[y : y + 96, x : x + 96]
            moved[y : y + 96, x : x + 96] = fourier_shift(
                crop, 0.3 * np.sin(k / 9), 0.5 * np.cos(k / 7)
            )
        frames.append(np.clip(moved + rng.normal(0, 1.5, moved.shape), 0, 255).astype(np.uint8))
    ref = frames[0]
    t0 = time.perf_counter()
    for f in frames:
        for fc in facets:
            win = f[fc.y0 - 6 : fc.y0 + fc.size + 6, fc.x0 - 6 : fc.x0 + fc.size + 6]
            tpl = ref[fc.y0 : fc.y0 + fc.size, fc.x0 : fc.x0 + fc.size]
            cv2.minMaxLoc(cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED))
    base = len(frames) / (time.perf_counter() - t0)
    dic_displacements(ref, frames[:2], facets, search_px=6)  # warm: Numba's cached kernel
    t0 = time.perf_counter()
    d, _, _ = dic_displacements(ref, frames, facets, search_px=6)
    fps = len(frames) / (time.perf_counter() - t0)
    print(
        f"dic_8_facets_1920x1080: {fps:.0f} frames/s (baseline: {base:.0f}, ratio: "
        f"{fps / base:.2f}x; baseline = integer ZNCC only; target 200)"
    )
    pts = np.array([f.centre for f in facets], np.float32).reshape(-1, 1, 2)
    t0 = time.perf_counter()
    lk = [
        cv2.calcOpticalFlowPyrLK(ref, f, pts, None, winSize=(41, 41), maxLevel=2)[0] for f in frames
    ]
    lk_fps = len(frames) / (time.perf_counter() - t0)
    true = np.array([[0.3 * np.sin(k / 9), 0.5 * np.cos(k / 7)] for k in range(len(frames))])
    true = true - true[0]
    err_dic = np.sqrt(np.nanmean((d - true[:, None, :]) ** 2))
    err_lk = np.sqrt(np.mean((np.array(lk)[:, :, 0, :] - pts[:, 0, :] - true[:, None, :]) ** 2))
    print(
        f"dic_vs_pyramidal_lk: {fps:.0f} frames/s (baseline: {lk_fps:.0f}, ratio: "
        f"{fps / lk_fps:.2f}x; baseline = cv2.calcOpticalFlowPyrLK on the same 8 points); "
        f"RMS error {err_dic:.4f} px against LK's {err_lk:.4f} px (targets moved by an "
        "exact Fourier shift)"
    )


def dic_grid_benchmark() -> None:
    """A grid of 80 subsets of 21 px on a 334×250 frame (the Tacoma film's size and
    density): the frame's B-spline fitted once (:func:`twin.tracking.icgn.frame_splines`)
    against one window per registration step, the baseline, in the same run."""
    from unittest import mock

    import twin.tracking.dic as dic
    from twin.render.frames import fourier_shift
    from twin.render.geometry import speckle_pattern
    from twin.tracking.dic import dic_displacements
    from twin.tracking.facets import Facet

    rng = np.random.default_rng(1)
    pattern = cv2.resize(speckle_pattern(512, seed=3), (334, 250), interpolation=cv2.INTER_AREA)
    frames = [
        np.clip(20 + 200 * fourier_shift(pattern, 0.8 * np.sin(k / 5), 0.6 * np.cos(k / 4))
                + rng.normal(0, 1.0, pattern.shape), 0, 255).astype(np.uint8)
        for k in range(40)
    ]  # fmt: skip
    facets = [Facet(i, 17 + 30 * (i % 10), 12 + 28 * (i // 10), 21) for i in range(80)]
    dic_displacements(frames[0], frames[:2], facets)  # warm: Numba's cached kernel
    whole = len(frames) / best_of(lambda: dic_displacements(frames[0], frames, facets), 2)
    with mock.patch.object(dic, "WHOLE_FRAME_PX_PER_SUBSET", 0):
        windows = len(frames) / best_of(lambda: dic_displacements(frames[0], frames, facets), 2)
    print(
        f"dic_80_subsets_334x250: {whole:.0f} frames/s (baseline: {windows:.0f}, ratio: "
        f"{whole / windows:.2f}x; baseline = a B-spline window per registration step)"
    )


if __name__ == "__main__":
    main()
