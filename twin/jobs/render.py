"""The run folder of ``twin render``: PNG frames, ground truth, scene and ``render.json``."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import ModuleType

from twin.backend import choose_variant
from twin.errors import TwinError
from twin.fileio import atomic_text, write_png
from twin.jobs.folder import claim_folder, finish_folder
from twin.plan.brightness import peak_saturates, peak_sigma_dn
from twin.render.appearance import MarkerAppearance, photometric_factor
from twin.render.frames import FrameRenderer
from twin.render.params import RenderParams
from twin.render.staged import staged_renderer
from twin.scene.io import save_scene
from twin.scene.models import Marker, Scene
from twin.structure.simulate import simulate
from twin.structure.truth import GroundTruth, save_ground_truth

_WORKER: dict = {}


def parse_frames(spec: str | None, total: int) -> range:
    """``START:STOP`` (either side optional) as a range of frame indices.

    Parameters
    ----------
    spec : str or None
        ``"10:20"``, ``":20"``, ``"10:"``, ``"7"`` or None (all).
    total : int
        Frames in the record.

    Returns
    -------
    range

    Raises
    ------
    TwinError
        Naming ``--frames`` when the text is not a range or lies outside ``0:total``.
    """
    if not spec:
        return range(total)
    try:
        a, b = spec.split(":", 1) if ":" in spec else (spec, str(int(spec) + 1))
        start = int(a) if a else 0
        stop = int(b) if b else total
    except ValueError:
        raise TwinError(f"--frames: {spec!r} is not START:STOP") from None
    if stop <= start:
        raise TwinError(f"--frames: {spec!r} holds no frame (STOP {stop} ≤ START {start})")
    if not 0 <= start < stop <= total:
        raise TwinError(f"--frames: {spec!r} is outside the record's 0:{total} frames")
    return range(start, stop)


def _init_worker(renderer: FrameRenderer, gt: GroundTruth, folder: str) -> None:
    _WORKER.update(renderer=renderer, gt=gt, folder=Path(folder))


def _fast_frame(k: int) -> int:
    r, gt, folder = _WORKER["renderer"], _WORKER["gt"], _WORKER["folder"]
    write_png(folder / f"frame_{k:06d}.png", r.frame_fast(gt, k))
    return k


def _frames_in_pool(
    renderer: FrameRenderer, gt: GroundTruth, indices: range, frame_dir: Path, workers: int
) -> Iterator[int]:
    with ProcessPoolExecutor(
        workers, initializer=_init_worker, initargs=(renderer, gt, str(frame_dir))
    ) as pool:
        yield from pool.map(_fast_frame, indices, chunksize=16)


def render_run(
    scene: Scene,
    out_dir: str | os.PathLike[str],
    params: RenderParams | None = None,
    *,
    workers: int = 1,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """Simulate, render and write a run folder.

    Parameters
    ----------
    scene : Scene
        The set-up.
    out_dir : path-like
        Run folder: frames/frame_NNNNNN.png, ground truth, scene.toml, render.json.
    params : RenderParams, optional
        spp, seed, mode and frame range (defaults: 64 spp, seed 0, fast, all frames).
    workers : int
        Processes for the fast path.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    dict
        The metadata written to ``render.json``.
    """
    params = params or RenderParams()
    gt, _, _ = simulate(scene)
    indices = parse_frames(params.frames, len(gt.times_s))  # before anything is written
    choose_variant(params.variant)  # a CUDA request without a device: refused before writing
    out = claim_folder(out_dir, "render", scene)
    frame_dir = out / "frames"
    frame_dir.mkdir(parents=True, exist_ok=True)
    save_ground_truth(gt, out)
    save_scene(scene, out / "scene.toml")
    mi, renderer = staged_renderer(
        scene, gt, spp=params.spp, seed=params.seed, progress=progress, variant=params.variant
    )
    if params.mode == "fast" and workers > 1:
        written: Iterable[int] = _frames_in_pool(renderer, gt, indices, frame_dir, workers)
    else:
        written = _frames_here(renderer, gt, indices, frame_dir, params, mi)
    for done, _ in enumerate(written, 1):
        if progress:
            progress("frames", done, len(indices))
    meta = render_metadata(
        scene, renderer, indices, mode=params.mode, spp=params.spp, seed=params.seed
    )
    atomic_text(out / "render.json", json.dumps(meta, indent=2))
    finish_folder(out)
    return meta


def _frames_here(
    renderer: FrameRenderer,
    gt: GroundTruth,
    indices: range,
    frame_dir: Path,
    params: RenderParams,
    mi: ModuleType,
) -> Iterator[int]:
    for k, frame in renderer.frames(gt, indices, mode=params.mode, mi=mi, spp=params.spp):
        write_png(frame_dir / f"frame_{k:06d}.png", frame)
        yield k


def render_metadata(
    scene: Scene,
    renderer: FrameRenderer,
    indices: range,
    *,
    mode: str,
    spp: int,
    seed: int,
    frame_files: str = "frames/frame_{index:06d}.png",
) -> dict:
    """What ``render.json`` holds.

    Parameters
    ----------
    scene : Scene
        The set-up.
    renderer : FrameRenderer
        With its marker appearances.
    indices : range
        Frames rendered.
    mode : str
        ``fast`` or ``full``.
    spp, seed : int
        Render settings.
    frame_files : str
        Pattern of the frame files, relative to the run folder.

    Returns
    -------
    dict
        Settings, ROI, and per marker the crop, rest image position, photometric factor
        and expected peak DN (``saturated`` when its noise reaches ``saturation_dn``).
    """
    return {
        "scene": scene.name,
        "mode": mode,
        "spp": spp,
        "seed": seed,
        "frames": [indices.start, indices.stop],
        "frame_rate_hz": scene.camera.frame_rate_hz,
        "roi_px": list(scene.sensor.roi_box),
        "frame_files": frame_files,
        "saturation_dn": renderer.sensor.saturation_dn,
        "markers": [
            _marker_meta(scene, renderer, a, m)
            for a, m in zip(renderer.appearances, scene.markers, strict=True)
        ],
    }


def _marker_meta(
    scene: Scene, renderer: FrameRenderer, app: MarkerAppearance, marker: Marker
) -> dict:
    """Crop, rest position, photometric factor, expected peak and saturation of a marker."""
    mean = renderer.sensor.mean_dn(app.image, scene.camera.exposure_s)
    peak = float(mean.max())
    near_peak = float((mean >= peak - peak_sigma_dn(peak, renderer.sensor)).sum())
    return {
        "id": app.marker_id,
        "crop_px": [app.crop.u0, app.crop.v0, app.crop.width, app.crop.height],
        "rest_uv_px": list(app.rest_uv_px),
        "photometric_factor": photometric_factor(scene, marker),
        "peak_mean_dn": peak,
        "saturated": peak_saturates(peak, renderer.sensor, near_peak),
    }
