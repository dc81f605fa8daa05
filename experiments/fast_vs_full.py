"""The fast path against full rendering over a whole tap: 240 frames of the dual-side truss.

The fast path renders each marker once (64 spp) and moves the image by its exact sub-pixel
motion; the full path re-renders every marker at every sub-exposure instant (64 spp a
frame, split over the 3 samples) — what the GPU would make routine (issue 19). Both noise-
free radiance frames are measured the same way (intensity-weighted centroid of each
marker's crop) over frames 110–349 (the hand tap is at 0.5 s, frame 120: the fastest
motion and the most motion blur of the record). Reported per marker: the RMS of the fast −
full centroid difference of the motion (each path relative to its own mean over the ten
frames before the tap, so a constant offset of the two renders does not count), its mean,
and each path's RMS against the true image motion (the mean over the sub-exposure instants
of the projected centre); and, over all markers, the RMS at rest (where the fast path is
exact: the full path's own Monte Carlo noise) and while moving. The fast path's claim is
≤ 0.02 px (tests/test_render.py checks three frames at 384 spp).
Usage: ``python experiments/fast_vs_full.py [--out DIR] [--variant llvm|cuda|auto]``
(12 min on 2 cores with llvm) →
``fast_vs_full.csv``, ``fast_vs_full.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import console, print_table, save_figure, write_csv

from twin.allocator import keep_freed_memory
from twin.backend import choose_variant, load_mitsuba
from twin.errors import TwinError
from twin.render.appearance import render_appearances, virtual_position
from twin.render.frames import FrameRenderer, camera_at, marker_positions_at, sub_exposure_times
from twin.scene import load_scene
from twin.structure.simulate import simulate

FRAMES = range(110, 350)
TAP_FRAME = 120  # the hand tap at 0.5 s, 240 fps
SPP = 64


def centroids(radiance: np.ndarray, fr: FrameRenderer) -> np.ndarray:
    """(markers, 2) intensity-weighted centroid of each marker's crop, frame pixels."""
    ru, rv, _, _ = fr.roi
    out = []
    for app in fr.appearances:
        # the crop clipped to the frame (the sensor's ROI)
        v0, u0 = max(app.crop.v0 - rv, 0), max(app.crop.u0 - ru, 0)
        v1 = min(app.crop.v0 - rv + app.crop.height, radiance.shape[0])
        u1 = min(app.crop.u0 - ru + app.crop.width, radiance.shape[1])
        img = radiance[v0:v1, u0:u1].astype(float)
        yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
        s = img.sum()
        out.append((u0 + (xx * img).sum() / s, v0 + (yy * img).sum() / s))
    return np.array(out)


def true_motion(sc, gt, fr: FrameRenderer, k: int) -> np.ndarray:
    """(markers, 2) projected image centre averaged over the exposure's sample instants."""
    times = sub_exposure_times(sc, gt.times_s[k], fr.exposure_samples)
    pos = marker_positions_at(gt, times)
    uv = np.zeros((len(sc.markers), 2))
    for s, t in enumerate(times):
        cam = camera_at(sc, t, fr.camera)
        for j, mk in enumerate(sc.markers):
            uv[j] += cam.project(virtual_position(sc, mk, pos[s, j])[None])[0]
    return uv / len(times)


def _args() -> tuple[Path, str]:
    """``--out DIR`` (default out/fast_vs_full) and ``--variant llvm|cuda|auto``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out") / "fast_vs_full")
    parser.add_argument("--variant", default="llvm", choices=("llvm", "cuda", "auto"))
    args = parser.parse_args()
    try:
        variant = choose_variant(args.variant)
    except TwinError as exc:
        raise SystemExit(f"error: {exc}") from None
    args.out.mkdir(parents=True, exist_ok=True)
    return args.out, variant


def main() -> None:
    keep_freed_memory()  # as twin does (twin.allocator)
    out, variant = _args()
    mi = load_mitsuba(variant)
    console.print(f"variant: {variant}")
    sc = load_scene("dual_side_truss")
    gt, _, _ = simulate(sc)
    fr = FrameRenderer(sc, render_appearances(mi, sc, spp=SPP, seed=11), seed=11)
    fast, full, true = [], [], []
    t0 = time.perf_counter()
    for i, k in enumerate(FRAMES):
        fast.append(centroids(fr.radiance_fast(gt, k), fr))
        full.append(centroids(fr.radiance_full(mi, gt, k, spp=SPP), fr))
        true.append(true_motion(sc, gt, fr, k))
        if i % 20 == 19:
            console.print(f"{i + 1}/{len(FRAMES)} frames, {time.perf_counter() - t0:.0f} s")
    # motion: each path relative to its own mean over the frames before the tap (at rest)
    still = np.array([k < TAP_FRAME for k in FRAMES])
    fast, full, true = (np.array(a) - np.array(a)[still].mean(axis=0) for a in (fast, full, true))
    diff = fast - full
    rows = []
    for j, mk in enumerate(sc.markers):
        for a, axis in enumerate(("u", "v")):
            rows.append(
                {
                    "marker": mk.id,
                    "axis": axis,
                    "peak_motion_px": float(np.abs(true[:, j, a]).max()),
                    "rms_fast_minus_full_px": float(np.sqrt(np.mean(diff[:, j, a] ** 2))),
                    "mean_fast_minus_full_px": float(diff[:, j, a].mean()),
                    "rms_fast_vs_truth_px": float(np.sqrt(np.mean((fast - true)[:, j, a] ** 2))),
                    "rms_full_vs_truth_px": float(np.sqrt(np.mean((full - true)[:, j, a] ** 2))),
                }
            )
    write_csv(out / "fast_vs_full.csv", rows)
    print_table("fast path against full rendering (px)", rows)
    rms_still = float(np.sqrt(np.mean(diff[still] ** 2)))
    rms_moving = float(np.sqrt(np.mean(diff[~still] ** 2)))
    console.print(
        f"all markers and axes over {len(FRAMES)} frames: RMS fast − full "
        f"{np.sqrt(np.mean(diff**2)):.4f} px, worst axis "
        f"{max(r['rms_fast_minus_full_px'] for r in rows):.4f} px; at rest (the full "
        f"path's own {SPP}-spp noise: the fast path is exact there) {rms_still:.4f} px, "
        f"moving {rms_moving:.4f} px → the fast path's own error ≈ "
        f"{np.sqrt(max(rms_moving**2 - rms_still**2, 0.0)):.4f} px; full path "
        f"{len(FRAMES) / (time.perf_counter() - t0):.3f} frames/s with the centroids"
    )
    j = int(np.argmax([np.abs(true[:, i, 1]).max() for i in range(len(sc.markers))]))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    a1.plot(list(FRAMES), true[:, j, 1], "k-", lw=1, label="true")
    a1.plot(list(FRAMES), fast[:, j, 1], "C0.", ms=3, label="fast")
    a1.plot(list(FRAMES), full[:, j, 1], "C3x", ms=3, label="full")
    a1.set_ylabel(f"marker {sc.markers[j].id} v motion (px)")
    a1.legend()
    a2.plot(list(FRAMES), diff[:, :, 1], lw=0.6)
    a2.set_ylabel("fast − full, v (px), every marker")
    a2.set_xlabel("frame")
    save_figure(fig, out / "fast_vs_full.png")


if __name__ == "__main__":
    main()
