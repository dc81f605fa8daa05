"""Batches of a dataset's frames rendered as Dask tasks, on this machine or a cluster.

Each task draws one batch of frames from the (scattered) frame renderer and record, writes
its frame files (each renamed into place whole) and its Zarr chunk (one chunk per batch:
no two tasks write the same chunk) straight into the dataset, and returns the files'
checksums; the client journals a batch only when its task has finished, so a batch whose
worker died is redone (by Dask, on another worker, or by a rerun) and a killed client or
scheduler resumes where the journal stops. A frame's noise is seeded by its own index,
so which worker draws it does not matter: the bytes are those of a serial run.
"""

from __future__ import annotations

import copy
import hashlib
import os
import uuid
from collections.abc import Callable
from concurrent.futures import CancelledError
from pathlib import Path

import numpy as np

from twin.dataset.manifest import frame_name
from twin.errors import TwinError
from twin.fileio import atomic_bytes, encode_frame
from twin.render.frames import FrameRenderer
from twin.structure.truth import GroundTruth

Entries = list[tuple[str, str, int]]


def write_frame_file(out: Path, k: int, fmt: str, frame: np.ndarray) -> Entries:
    """Write frame ``k`` as ``frames/frame_NNNNNN.png|tiff`` (atomically); its journal entry."""
    rel = frame_name(k, fmt)
    data = encode_frame(frame, ".png" if fmt == "png" else ".tiff", rel)
    atomic_bytes(out / rel, data)
    return [(rel, hashlib.sha256(data).hexdigest(), len(data))]


def render_batch(
    renderer: FrameRenderer,
    gt: GroundTruth,
    out: str,
    fmt: str,
    indices: list[int],
    zarr_start: int | None,
    mode: str,
    spp: int,
    variant: str,
) -> Entries:
    """One Dask task: frames ``indices`` drawn, written, checksummed.

    Parameters
    ----------
    renderer, gt : FrameRenderer, GroundTruth
        The dataset's frame renderer and record (scattered to the workers).
    out : str
        The dataset folder (a file system every worker shares).
    fmt : {"png", "tiff16"}
        Frame files.
    indices : list of int
        The batch's frames.
    zarr_start : int, optional
        Position of the batch's first frame in ``frames.zarr`` (None: no Zarr).
    mode, spp, variant : str, int, str
        As :class:`twin.render.params.RenderParams`.

    Returns
    -------
    list of (path, sha256, bytes)
        The journal entries of the batch (``@zarr/<batch>`` for its chunk).
    """
    from twin.jobs.cluster import one_render_thread, one_thread

    mi = one_render_thread(variant) if mode == "full" else None
    if mi is None:
        one_thread()
    r = copy.deepcopy(renderer)  # its scratch buffers are its own, whatever the thread
    root = Path(out)
    stack = [f for _, f in r.frames(gt, indices, mode=mode, mi=mi, spp=spp)]
    entries = [
        e for k, f in zip(indices, stack, strict=True) for e in write_frame_file(root, k, fmt, f)
    ]
    if zarr_start is not None:
        import zarr

        arr = zarr.open_array(root / "frames.zarr", mode="r+")
        arr[zarr_start : zarr_start + len(stack)] = np.stack(stack)
        entries.append((f"@zarr/{zarr_start // arr.chunks[0]}", "-", 0))
    return entries


def render_on_dask(
    client,
    out: Path,
    fmt: str,
    batches: list[range],
    pending: list[int],
    chunk: int,
    zarr: bool,
    renderer: FrameRenderer,
    gt: GroundTruth,
    params,
    settle: Callable[[Entries, int], None],
) -> None:
    """Render the pending batches as tasks on ``client``'s cluster; ``settle(entries, n)``
    journals each batch as its task finishes (in any order)."""
    # a fresh key per generation: content-hashed keys could meet an earlier one's release
    tag = uuid.uuid4().hex[:8]
    r_f, gt_f = client.scatter([renderer, gt], broadcast=True, hash=False)
    futures = {}
    for i, b in enumerate(pending):
        fut = client.submit(
            render_batch,
            r_f,
            gt_f,
            os.fspath(out.resolve()),
            fmt,
            list(batches[b]),
            b * chunk if zarr else None,
            params.mode,
            params.spp,
            params.variant,
            key=f"batch-{tag}-{b}",
            pure=False,
            priority=-i,
        )
        futures[fut] = b
    collect(
        futures,
        lambda b: f"batch {b} (frames {batches[b].start}–{batches[b].stop - 1})",
        lambda b, entries: settle(entries, len(batches[b])),
        "the finished batches are journalled",
    )


def collect(
    futures: dict,
    describe: Callable[[object], str],
    on_done: Callable[[object, object], None],
    kept: str,
    *,
    completed: Callable | None = None,
) -> None:
    """Hand each Dask task's result to ``on_done(key, result)`` as the tasks finish
    (``futures`` maps each future to its key). A task that did not finish cancels the rest
    and raises its one-line error (:func:`task_error`, ``describe(key)`` naming it); a
    scheduler that goes away raises one line saying what is ``kept`` for a rerun.
    ``completed`` stands for :func:`dask.distributed.as_completed` (tests)."""
    if completed is None:
        from dask.distributed import as_completed as completed
    try:
        for fut in completed(futures):
            key = futures[fut]
            if fut.status != "finished":
                for other in futures:
                    other.cancel()
                raise task_error(fut, describe(key))
            on_done(key, fut.result())
    except (OSError, TimeoutError, CancelledError) as exc:  # the scheduler went away
        raise TwinError(
            f"lost the Dask cluster ({type(exc).__name__}: {exc}); {kept}: rerun to resume"
        ) from None


def task_error(fut, what: str) -> TwinError:
    """The one-line error of a Dask task that did not finish (raised, cancelled, lost)."""
    err = fut.exception() if fut.status == "error" else None
    if isinstance(err, TwinError):
        return err
    why = f"{type(err).__name__}: {err}" if err is not None else f"the task was {fut.status}"
    return TwinError(f"{what} failed on the cluster: {why}; rerun to resume")
