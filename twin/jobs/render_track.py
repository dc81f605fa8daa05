"""The main job's frame stage: the fast path's frames drawn and tracked, every N-th one
kept as a PNG sample.

On two or more cores a long record is drawn by two worker processes
(:mod:`twin.jobs.parallel_frames`): for binarised-moment tracking they measure the frames
themselves and send back only the moments; for DIC (printed targets) they send the ROI
windows; they write the PNG samples themselves. Either way the tracks are the ones one
process would make, bit for bit.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.fileio import write_png
from twin.jobs.background import children_pay
from twin.optics.layout import SceneLayout
from twin.plan.windows import tracking_windows
from twin.render.frames import FrameRenderer
from twin.render.params import RenderParams
from twin.render.staged import staged_renderer
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth
from twin.tracking.rois import Roi
from twin.tracking.track import collect_tracks, track_scene_frames, tracked_by_dic
from twin.tracking.tracks import Tracks

Progress = Callable[[str, int, int], None]

#: Shortest record worth starting worker processes for.
MIN_PARALLEL_FRAMES = 480

#: Binarisation level θ of the main job's tracking [Eq. (3.7)] (``track``'s default).
THRESHOLD_DN = 10.0

STAGE = "frames → tracking"


def workers_asked() -> int | None:
    """``TWIN_FRAME_WORKERS`` (≥ 1; 1 renders here), None where it is not set."""
    env = os.environ.get("TWIN_FRAME_WORKERS")
    if env is None:
        return None
    try:
        n = int(env)
    except ValueError:
        n = 0
    if n < 1:
        raise TwinError(f"TWIN_FRAME_WORKERS: {env!r} is not a whole number ≥ 1")
    return n


def frame_workers(n_frames: int) -> int:
    """Processes that render the frames: two where there are two cores and a record long
    enough to pay for their start, unless ``TWIN_FRAME_WORKERS`` says otherwise."""
    asked = workers_asked()
    if asked is not None:
        return asked
    return 2 if children_pay() and n_frames >= MIN_PARALLEL_FRAMES else 1


def _moments_in_workers(scene: Scene) -> bool:
    """Whether the workers can measure the frames themselves: binarised moments (not DIC)
    by the compiled kernel (Numba installed)."""
    if tracked_by_dic(scene):
        return False
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def render_and_track(
    scene: Scene,
    gt: GroundTruth,
    out: Path,
    params: RenderParams,
    sample_every: int,
    step,
    layout: SceneLayout,
    motion_px: np.ndarray | None = None,
) -> tuple[Tracks, list[Roi]]:
    """Render the appearances, then draw every frame of the record by the fast path and
    track it; every ``sample_every``-th frame is written to ``out/frames`` as PNG.
    ``layout`` is the scene's optical layout (camera, mirror chains, predicted images),
    ``motion_px`` each marker's largest image motion: the tracking windows are the plan's
    (:func:`twin.plan.windows.tracking_windows`)."""
    _, renderer = staged_renderer(
        scene,
        gt,
        spp=params.spp,
        seed=params.seed,
        progress=step,
        variant=params.variant,
        layout=layout,
    )
    rois = tracking_windows(scene, layout, motion_px)
    n = len(gt.times_s)
    workers = frame_workers(n)

    sample = functools.partial(write_sample, out / "frames")  # picklable: runs in workers
    if workers > 1 and _moments_in_workers(scene):
        from twin.jobs.parallel_frames import parallel_moments

        batches = parallel_moments(
            renderer,
            gt,
            range(n),
            rois,
            threshold_dn=THRESHOLD_DN,
            saturation_dn=scene.sensor.saturation_dn,
            workers=workers,
            whole_every=sample_every,
            on_whole=sample,
        )
        return collect_tracks(_counted(batches, n, step), rois), rois
    if workers > 1:
        frames = _parallel_frames(renderer, gt, rois, sample, sample_every, step, workers)
    else:
        frames = _rendered_frames(renderer, gt, sample, sample_every, step)
    return track_scene_frames(scene, frames, rois, threshold_dn=THRESHOLD_DN), rois


def write_sample(folder: Path, k: int, frame: np.ndarray) -> None:
    """Frame k as ``folder/frame_NNNNNN.png`` (atomically)."""
    write_png(folder / f"frame_{k:06d}.png", frame)


def _counted(
    batches: Iterator[tuple[list[int], tuple]], n: int, step: Progress
) -> Iterator[tuple[list[int], tuple]]:
    """The batches, the stage's progress advanced after each."""
    done = 0
    for ks, res in batches:
        yield ks, res
        done += len(ks)
        step(STAGE, done, n)


def _rendered_frames(
    renderer: FrameRenderer,
    gt: GroundTruth,
    sample: Callable[[int, np.ndarray], None],
    sample_every: int,
    step: Progress,
) -> Iterator[tuple[int, np.ndarray]]:
    """Frames of the fast path, every ``sample_every``-th one also passed to ``sample``."""
    n = len(gt.times_s)
    for k in range(n):
        frame = renderer.frame_fast(gt, k)
        if k % sample_every == 0:
            sample(k, frame)
        step(STAGE, k + 1, n)
        yield k, frame


def _parallel_frames(
    renderer: FrameRenderer,
    gt: GroundTruth,
    rois: list[Roi],
    sample: Callable[[int, np.ndarray], None],
    sample_every: int,
    step: Progress,
    workers: int,
) -> Iterator[tuple[int, np.ndarray]]:
    """As :func:`_rendered_frames`, the frames drawn by ``workers`` processes (the
    trackers' ROIs exact, the sampled frames whole)."""
    from twin.jobs.parallel_frames import parallel_frames

    n = len(gt.times_s)
    for k, frame in parallel_frames(
        renderer, gt, range(n), rois, workers=workers, whole_every=sample_every, on_whole=sample
    ):
        step(STAGE, k + 1, n)
        yield k, frame
