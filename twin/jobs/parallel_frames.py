"""Frames of the fast path rendered by worker processes for a tracker in this one.

A frame is 1.5 MB and the trackers read only their ROIs, so a worker sends back only the
ROI windows of each frame; here they are put back into a blank frame at the same place.
The tracker sees exactly the pixels it would read from the whole frame (each frame's noise
is seeded by its own index, so which process draws it does not matter). Every
``whole_every``-th frame is handed whole to ``on_whole`` *in the worker* (e.g. to write it
as a PNG sample: the encoding is shared by the workers and the frame never crosses).

For binarised-moment tracking (:func:`parallel_moments`) the worker measures the frame it
has just drawn with the same compiled kernel and sends back only the moments: no pixels
cross between processes, the main process only gathers.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

import numpy as np

from twin.errors import TwinError
from twin.render.frames import FrameRenderer
from twin.structure.truth import GroundTruth
from twin.tracking.rois import Roi
from twin.tracking.track import check_rois_fit, measure_binary, roi_table, saturation_level

#: Frames per task: enough to amortise the pickling, few enough to keep both workers busy.
CHUNK = 48

_WORKER: dict = {}


def _boxes(rois: list[Roi], shape: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """(row0, row1, col0, col1) of each ROI, clipped to the frame."""
    h, w = shape
    return [
        (max(r.y0, 0), min(r.y0 + r.height, h), max(r.x0, 0), min(r.x0 + r.width, w)) for r in rois
    ]


def _shape(renderer: FrameRenderer) -> tuple[int, int]:
    """(rows, columns) of the renderer's frames (its ROI)."""
    _, _, w, h = renderer.roi
    return h, w


@contextmanager
def _pool(workers: int, init: tuple) -> Iterator[ProcessPoolExecutor]:
    """The worker processes; one that dies (killed for memory, a crash in native code)
    is a one-line TwinError, not a traceback."""
    # forked where the platform can: the renderer and the truth are inherited, not pickled
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    try:
        with ProcessPoolExecutor(workers, ctx, initializer=_init, initargs=init) as pool:
            yield pool
    except BrokenProcessPool:
        raise TwinError(
            "a frame worker process died (killed for memory or crashed); "
            "TWIN_FRAME_WORKERS=1 draws the frames in this one process"
        ) from None


def _init(
    renderer: FrameRenderer,
    gt: GroundTruth,
    rois: list[Roi],
    whole_every: int,
    on_whole: Callable[[int, np.ndarray], None] | None,
    measure: tuple[float, int] | None = None,
) -> None:
    boxes = _boxes(rois, _shape(renderer))
    _WORKER.update(renderer=renderer, gt=gt, boxes=boxes, every=whole_every, on_whole=on_whole)
    if measure is not None:
        _WORKER.update(table=roi_table(rois), measure=measure)


def _drawn(ks: list[int]) -> Iterator[tuple[int, np.ndarray]]:
    """Frames ks drawn here, every ``whole_every``-th one first passed to ``on_whole``."""
    r, gt, every, on_whole = (_WORKER[n] for n in ("renderer", "gt", "every", "on_whole"))
    for k in ks:
        frame = r.frame_fast(gt, k)
        if on_whole is not None and k % every == 0:
            on_whole(k, frame)
        yield k, frame


def _measure(ks: list[int]) -> tuple[list[int], tuple[np.ndarray, ...]]:
    """Frames ks drawn and measured here: their moments."""
    table, (threshold_dn, saturation) = _WORKER["table"], _WORKER["measure"]
    parts = []
    for _, frame in _drawn(ks):
        res = measure_binary(frame[None], table, threshold_dn, saturation, serial=True)
        if res is None:
            raise TwinError("the compiled moment kernel cannot run in a worker process")
        parts.append(res)
    return ks, tuple(np.concatenate([p[i] for p in parts]) for i in range(4))


def _render(ks: list[int]) -> list[tuple[int, list[np.ndarray]]]:
    """Frames ks drawn here: the ROI windows of each."""
    boxes = _WORKER["boxes"]
    return [(k, [frame[a:b, c:d].copy() for a, b, c, d in boxes]) for k, frame in _drawn(ks)]


def _whole(
    crops: list[np.ndarray], boxes: list, shape: tuple[int, int], dtype: np.dtype
) -> np.ndarray:
    frame = np.zeros(shape, dtype)
    for (a, b, c, d), crop in zip(boxes, crops, strict=True):
        frame[a:b, c:d] = crop
    return frame


def parallel_frames(
    renderer: FrameRenderer,
    gt: GroundTruth,
    indices: range,
    rois: list[Roi],
    *,
    workers: int,
    whole_every: int,
    on_whole: Callable[[int, np.ndarray], None] | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """(k, frame) in order, rendered by ``workers`` processes, exact inside ``rois`` and
    zero outside them; every ``whole_every``-th frame is passed whole to ``on_whole`` in the
    worker that drew it (so it must be picklable where processes are not forked: a
    module-level function or a ``functools.partial`` of one)."""
    dtype = np.dtype(renderer.sensor.dtype)
    shape = _shape(renderer)
    boxes = _boxes(rois, shape)
    tasks = [list(indices[i : i + CHUNK]) for i in range(0, len(indices), CHUNK)]
    with _pool(workers, (renderer, gt, rois, whole_every, on_whole)) as pool:
        for batch in pool.map(_render, tasks):
            for k, crops in batch:
                yield k, _whole(crops, boxes, shape, dtype)


def parallel_moments(
    renderer: FrameRenderer,
    gt: GroundTruth,
    indices: range,
    rois: list[Roi],
    *,
    threshold_dn: float,
    saturation_dn: int | None,
    workers: int,
    whole_every: int,
    on_whole: Callable[[int, np.ndarray], None] | None = None,
) -> Iterator[tuple[list[int], tuple[np.ndarray, ...]]]:
    """(frame indices, (x, y, M00, flags)) in order, batch by batch — what
    :func:`twin.tracking.track.measure_binary` gives on the frames — drawn and measured
    by ``workers`` processes; every ``whole_every``-th frame is also passed whole to
    ``on_whole`` in the worker that drew it (see :func:`parallel_frames`). Feed it to
    :func:`twin.tracking.track.collect_tracks`."""
    check_rois_fit(_shape(renderer), rois, indices[0] if len(indices) else 0)
    sat = saturation_level(np.dtype(renderer.sensor.dtype), saturation_dn)
    tasks = [list(indices[i : i + CHUNK]) for i in range(0, len(indices), CHUNK)]
    init = (renderer, gt, rois, whole_every, on_whole, (threshold_dn, sat))
    with _pool(workers, init) as pool:
        yield from pool.map(_measure, tasks)
