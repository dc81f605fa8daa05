"""Track marker centroids through a sequence of frames."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from twin.errors import TwinError
from twin.tracking.centroid import (
    AT_EDGE,
    LOST,
    SATURATED,
    SIZE_JUMP,
    binary_moments,
    quality_flags,
    weighted_centroid,
)
from twin.tracking.kernels import batch_moments
from twin.tracking.rois import Roi


@dataclass(frozen=True)
class Tracks:
    """Centroids in frame pixels per frame and marker, with reason flags."""

    frame_index: np.ndarray  # (T,)
    marker_ids: np.ndarray  # (M,)
    x_px: np.ndarray  # (T, M), NaN where flagged
    y_px: np.ndarray
    diameter_px: np.ndarray  # Eq. (3.8)
    flags: np.ndarray  # (T, M) bit mask, see twin.tracking.centroid


def _stack(frame: np.ndarray, rois: list[Roi]) -> np.ndarray:
    return np.stack([frame[r.y0 : r.y0 + r.height, r.x0 : r.x0 + r.width] for r in rois])


def track(
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    threshold: float = 10.0,
    method: str = "binary",
    chunk: int = 128,
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Binarised-moment (Eqs. 3.7–3.11) or intensity-weighted centroids in every ROI.

    Flagged samples (lost, saturated, touching the ROI border, or with an area more than
    30 % off the first good frame's) are NaN in x/y; the flag says why.
    """
    if method not in ("binary", "weighted"):
        raise TwinError(f"--method: {method!r} is not 'binary' or 'weighted'")
    by_size: dict[tuple[int, int], list[int]] = {}
    for i, r in enumerate(rois):
        by_size.setdefault((r.height, r.width), []).append(i)
    groups = [np.array(v) for v in by_size.values()]
    checked_shapes: set[tuple[int, ...]] = set()
    roi_table = np.array([[r.x0, r.y0, r.width, r.height] for r in rois], dtype=np.int64)
    idx, xs, ys, ds, fl = [], [], [], [], []
    reference = None
    buf: list[tuple[int, np.ndarray]] = []

    def flush() -> None:
        nonlocal reference
        if not buf:
            return
        for k, frame in buf:
            if frame.shape in checked_shapes:
                continue
            for r in rois:
                if r.y0 + r.height > frame.shape[0] or r.x0 + r.width > frame.shape[1]:
                    raise TwinError(
                        f"frame {k}: ROI of marker {r.marker_id} lies outside the "
                        f"{frame.shape[1]}×{frame.shape[0]} frame"
                    )
            checked_shapes.add(frame.shape)
        sat = 255 if buf[0][1].dtype == np.uint8 else 65535
        fast = None
        dtypes = {f.dtype for _, f in buf}
        if method == "binary" and len(dtypes) == 1 and buf[0][1].dtype in (np.uint8, np.uint16):
            fast = batch_moments([f for _, f in buf], roi_table, threshold, sat)
        if fast is not None:
            mom, fl2 = fast
            m00 = mom[..., 0]
            with np.errstate(invalid="ignore", divide="ignore"):
                x, y = mom[..., 1] / m00, mom[..., 2] / m00
            flags = (
                np.where(m00 == 0, LOST, 0)
                | np.where(fl2[..., 0] > 0, SATURATED, 0)
                | np.where(fl2[..., 1] > 0, AT_EDGE, 0)
            )
            finish(x, y, m00, flags)
            return
        stacks = [
            np.stack([_stack(f, [rois[i] for i in grp]) for _, f in buf]) for grp in groups
        ]  # per size group: (n, markers, H, W)
        parts = []
        for st in stacks:
            mom = binary_moments(st, threshold)
            if method == "binary":
                x, y = mom.centroid
            else:
                x, y = weighted_centroid(st, threshold)
            parts.append((x, y, mom))
        order = np.argsort(np.concatenate(groups))  # back to the ROI order

        def cat(arrays: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(arrays, axis=1)[:, order]

        x = cat([p[0] for p in parts])
        y = cat([p[1] for p in parts])
        m00 = cat([p[2].m00 for p in parts])
        flags = cat(
            [
                quality_flags(st, threshold, p[2], saturation=sat)
                for st, p in zip(stacks, parts, strict=True)
            ]
        )
        finish(x, y, m00, flags)

    def finish(x: np.ndarray, y: np.ndarray, m00: np.ndarray, flags: np.ndarray) -> None:
        nonlocal reference
        if reference is None:
            reference = np.where(m00[0] > 0, m00[0], np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            jump = np.abs(m00 / reference - 1.0) > 0.3
        flags = flags | np.where(jump, SIZE_JUMP, 0)
        ox = np.array([r.x0 for r in rois], float)
        oy = np.array([r.y0 for r in rois], float)
        bad = flags != 0
        xs.append(np.where(bad, np.nan, x + ox))
        ys.append(np.where(bad, np.nan, y + oy))
        ds.append(2.0 * np.sqrt(m00 / np.pi))
        fl.append(flags)
        idx.extend(k for k, _ in buf)
        if progress:
            progress(len(buf))
        buf.clear()

    for item in frames:
        buf.append(item)
        if len(buf) >= chunk:
            flush()
    flush()
    if not idx:
        raise TwinError("no frames to track")
    return Tracks(
        np.array(idx),
        np.array([r.marker_id for r in rois]),
        np.concatenate(xs),
        np.concatenate(ys),
        np.concatenate(ds),
        np.concatenate(fl),
    )
