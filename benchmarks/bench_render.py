"""Rendering benchmarks (CPU, llvm_ad_mono).

Run: ``.venv/bin/python benchmarks/bench_render.py [--variant llvm|cuda|auto]`` (llvm by
default; on a GPU machine run it with ``--variant cuda`` and again with ``llvm`` for the
baseline). Prints
- ``crop_spp_N``: seconds per physically rendered 150×150 corner-cube crop at N spp,
  against the 16-spp crop as the baseline;
- ``fast_path_fps``: frames per second of the fast path (render once, move exactly, motion
  blur from 3 sub-exposure samples, sensor noise) for the 18-marker dual-side scene
  (752×2048 frames), in one process against the fast path as it was before issue 19's
  fused kernels (measured in the same run, the same frames bit for bit; target ≥ 240
  frames/s) and against the full path (every marker re-rendered per frame at 64 spp);
  with 2 worker processes against one (target ≥ 1.7×);
- ``fast_path_haze_fps``: the same with heat haze (Cn² = 1e-14, 16 slabs × 256 modes: every
  marker's image moved by its turbulence tilt at each sub-exposure instant), against the
  fast path without it in the same run. Target: ≥ 100 frames/s.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

from twin.backend import choose_variant, load_mitsuba
from twin.errors import TwinError
from twin.optics.view import camera_model
from twin.render.appearance import render_crop
from twin.render.frames import FrameRenderer
from twin.render.mitsuba_scene import CropSpec
from twin.render.staged import frame_renderer
from twin.scene import load_scene
from twin.structure.simulate import simulate
from twin.structure.truth import GroundTruth

_STATE: dict = {}


def _init(renderer: FrameRenderer, gt: GroundTruth) -> None:
    _STATE.update(r=renderer, gt=gt)


def _frame(k: int) -> int:
    _STATE["r"].frame_fast(_STATE["gt"], k)
    return k


def _fps(draw, frames: range) -> float:
    """Frames per second of ``draw(k)`` over ``frames`` in this process."""
    t0 = time.perf_counter()
    for k in frames:
        draw(k)
    return len(frames) / (time.perf_counter() - t0)


def _previous_fast_path(fr: FrameRenderer, gt: GroundTruth, frames: range) -> float:
    """Frames/s of the fast path as it was before the fused kernels (the baseline of
    issue 19, measured in the same run): a fresh radiance frame each time, every marker's
    shifted window added by NumPy slicing, the lit pixels of the boxes read out through
    NumPy masks and concatenation. Same frames, bit for bit."""
    import twin.render.frames as frames_mod
    import twin.render.sensor_model as sensor_mod

    saved = frames_mod.compiled, sensor_mod._regions_kernels
    frames_mod.compiled = lambda name: None if name == "add_shifted_mean" else saved[0](name)
    sensor_mod._regions_kernels = lambda: (None, None)
    try:

        def fresh(k: int):
            radiance, lit = fr.lit_fast(gt, k)  # a fresh buffer each time
            return fr.expose(radiance, k, lit=lit)

        return _fps(fresh, frames)
    finally:
        frames_mod.compiled, sensor_mod._regions_kernels = saved


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description="rendering benchmarks")
    parser.add_argument("--variant", default="llvm", choices=("llvm", "cuda", "auto"))
    try:
        variant = choose_variant(parser.parse_args().variant)
    except TwinError as exc:
        raise SystemExit(f"error: {exc}") from None
    print(f"variant: {variant}")
    mi = load_mitsuba(variant)
    sc = load_scene("dual_side_truss")
    mk = sc.markers[4]
    uv = camera_model(sc).project(mk.position_m)
    crop = CropSpec(int(uv[0]) - 75, int(uv[1]) - 75, 150, 150)
    render_crop(mi, sc, mk, mk.position_m, crop, spp=4, seed=0)  # compile once
    times = {}
    for spp in (16, 64, 256):
        t0 = time.perf_counter()
        for rep in range(3):
            render_crop(mi, sc, mk, mk.position_m, crop, spp=spp, seed=rep)
        times[spp] = (time.perf_counter() - t0) / 3
    for spp, t in times.items():
        print(f"crop_spp_{spp}: {t:.3f} s (baseline: {times[16]:.3f}, ratio: {times[16] / t:.2f}x)")

    gt, _, _ = simulate(sc)
    fr = frame_renderer(mi, sc, gt, spp=64)
    frames = range(120, 1320)  # 1,200 frames: long enough that the pool's start does not count
    before = _previous_fast_path(fr, gt, frames)
    fps1 = _fps(lambda k: fr.frame_fast(gt, k), frames)
    print(
        f"fast_path_fps: {fps1:.1f} frames/s (baseline: {before:.1f}, ratio: "
        f"{fps1 / before:.2f}x; baseline = the fast path before issue 19's kernels; "
        "target 240)"
    )
    with ProcessPoolExecutor(2, initializer=_init, initargs=(fr, gt)) as pool:
        list(pool.map(_frame, range(0, 64)))  # warm the workers
        t0 = time.perf_counter()
        list(pool.map(_frame, frames, chunksize=100))
        fps2 = len(frames) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    fr.radiance_full(mi, gt, 130, spp=64)
    full_fps = 1 / (time.perf_counter() - t0)
    print(
        f"fast_path_fps_1_process: {fps1:.1f} frames/s (baseline: {full_fps:.3f}, ratio: "
        f"{fps1 / full_fps:.0f}x; baseline = full path)"
    )
    print(
        f"fast_path_fps_2_processes: {fps2:.1f} frames/s (baseline: {fps1:.1f}, ratio: "
        f"{fps2 / fps1:.2f}x; baseline = 1 process, target 1.7x)"
    )
    from twin.scene.atmosphere_models import Atmosphere

    hazy = FrameRenderer(
        sc.model_copy(update={"atmosphere": Atmosphere(cn2_m23=1e-14)}), fr.appearances, seed=0
    )
    fps_haze = _fps(lambda k: hazy.frame_fast(gt, k), frames)
    print(
        f"fast_path_haze_fps: {fps_haze:.1f} frames/s (baseline: {fps1:.1f}, ratio: "
        f"{fps_haze / fps1:.2f}x; target 100)"
    )


if __name__ == "__main__":
    main()
