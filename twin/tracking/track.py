"""Track marker centroids through a sequence of frames."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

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
from twin.tracking.ellipse import ellipse_centres
from twin.tracking.kernels import batch_moments
from twin.tracking.rois import Roi
from twin.tracking.tracks import Tracks

if TYPE_CHECKING:
    from twin.scene.models import Scene


#: A sample whose binarised area differs from the first good frame's by more than this
#: fraction is flagged ``SIZE_JUMP`` (a reflection or an occluder entering the ROI).
SIZE_JUMP_FRACTION = 0.3


def _stack(frame: np.ndarray, rois: list[Roi]) -> np.ndarray:
    return np.stack([frame[r.y0 : r.y0 + r.height, r.x0 : r.x0 + r.width] for r in rois])


def check_rois_fit(shape: tuple[int, ...], rois: list[Roi], k: int = 0) -> None:
    """Raise a TwinError naming the marker when an ROI lies outside a frame of ``shape``
    (rows, columns); ``k`` is the frame named in the message."""
    for r in rois:
        if r.x0 < 0 or r.y0 < 0 or r.y0 + r.height > shape[0] or r.x0 + r.width > shape[1]:
            raise TwinError(
                f"frame {k}: ROI of marker {r.marker_id} lies outside the "
                f"{shape[1]}×{shape[0]} frame"
            )


def _check_fit(buf: list[tuple[int, np.ndarray]], rois: list[Roi], seen: set) -> None:
    """Raise when an ROI lies outside a frame (each frame shape checked once)."""
    for k, frame in buf:
        if frame.shape not in seen:
            check_rois_fit(frame.shape, rois, k)
            seen.add(frame.shape)


def measure_binary(
    frames: np.ndarray | list[np.ndarray],
    roi_table: np.ndarray,
    threshold_dn: float,
    saturation: int,
    *,
    serial: bool = False,
) -> tuple[np.ndarray, ...] | None:
    """Binarised-moment centroids [Eqs. (3.7)–(3.11)] of a batch of frames by the compiled
    kernel.

    Parameters
    ----------
    frames : (n, H, W) ndarray or list of (H, W) ndarray
        8- or 16-bit frames.
    roi_table : (M, 4) ndarray
        Rows (x0, y0, width, height), as :func:`roi_table` gives them.
    threshold_dn : float
        Binarisation level θ [Eq. (3.7)].
    saturation : int
        Level counted as saturated (:func:`saturation_level`).
    serial : bool
        The kernel on one thread without a threading layer (what a forked worker process
        must use).

    Returns
    -------
    tuple of ndarray or None
        (x, y, M00, flags), each (n, M), x/y inside the ROI; None where the kernel cannot
        run (no Numba, mixed or non-integer pixel types). What :func:`track` computes per
        chunk, for callers that draw the frames elsewhere and send back only these.
    """
    if len({f.dtype for f in frames}) != 1 or frames[0].dtype not in (np.uint8, np.uint16):
        return None
    fast = batch_moments(frames, roi_table, threshold_dn, saturation, serial=serial)
    if fast is None:
        return None
    mom, fl2 = fast
    m00 = mom[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        x, y = mom[..., 1] / m00, mom[..., 2] / m00
    flags = (
        np.where(m00 == 0, LOST, 0)
        | np.where(fl2[..., 0] > 0, SATURATED, 0)
        | np.where(fl2[..., 1] > 0, AT_EDGE, 0)
    )
    return x, y, m00, flags


def _numpy_moments(
    frames: list[np.ndarray],
    rois: list[Roi],
    groups: list[np.ndarray],
    threshold_dn: float,
    method: str,
    saturation: int,
) -> tuple[np.ndarray, ...]:
    """Centroids of a chunk with numpy, the ROIs stacked per size group."""
    parts = []
    for grp in groups:
        st = np.stack([_stack(f, [rois[i] for i in grp]) for f in frames])  # (n, m, H, W)
        mom = binary_moments(st, threshold_dn)
        if method == "binary":
            x, y = mom.centroid
        elif method == "ellipse":
            x, y = ellipse_centres(st, threshold_dn)
        else:
            x, y = weighted_centroid(st, threshold_dn)
        parts.append((x, y, mom.m00, quality_flags(st, threshold_dn, mom, saturation=saturation)))
    order = np.argsort(np.concatenate(groups))  # back to the ROI order
    return tuple(np.concatenate([p[i] for p in parts], axis=1)[:, order] for i in range(4))


@dataclass
class _Collected:
    """Centroids gathered chunk by chunk, with the reference area of the first frame."""

    offsets: tuple[np.ndarray, np.ndarray]
    reference: np.ndarray | None = None
    parts: list[tuple[np.ndarray, ...]] = field(default_factory=list)
    frames: list[int] = field(default_factory=list)

    def add(
        self, index: list[int], x: np.ndarray, y: np.ndarray, m00: np.ndarray, flags: np.ndarray
    ) -> None:
        if self.reference is None:
            self.reference = np.where(m00[0] > 0, m00[0], np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            jump = np.abs(m00 / self.reference - 1.0) > SIZE_JUMP_FRACTION
        flags = flags | np.where(jump, SIZE_JUMP, 0)
        bad = flags != 0
        ox, oy = self.offsets
        self.parts.append(
            (
                np.where(bad, np.nan, x + ox),
                np.where(bad, np.nan, y + oy),
                2.0 * np.sqrt(m00 / np.pi),
                flags,
            )
        )
        self.frames.extend(index)


def saturation_level(dtype: np.dtype, saturation_dn: int | None) -> int:
    """The level a pixel of ``dtype`` counts as saturated at: ``saturation_dn`` (the
    scene sensor's) capped at the type's full scale, or the full scale (255 or 65535)."""
    full_scale = 255 if np.dtype(dtype) == np.uint8 else 65535
    return full_scale if saturation_dn is None else min(int(saturation_dn), full_scale)


def roi_table(rois: list[Roi]) -> np.ndarray:
    """(x0, y0, width, height) of each ROI as an (M, 4) int64 array."""
    return np.array([[r.x0, r.y0, r.width, r.height] for r in rois], dtype=np.int64)


def collect_tracks(
    batches: Iterable[tuple[list[int], tuple[np.ndarray, ...]]],
    rois: list[Roi],
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Tracks from measured batches: (frame indices, (x, y, M00, flags)) in frame order,
    x/y inside each ROI (as :func:`measure_binary` gives them). Flags size jumps against
    the first frame's area and puts the ROI offsets back."""
    table = roi_table(rois)
    out = _Collected((table[:, 0].astype(float), table[:, 1].astype(float)))
    for index, res in batches:
        out.add(index, *res)
        if progress:
            progress(len(index))
    if not out.frames:
        raise TwinError("no frames to track")
    x, y, d, fl = (np.concatenate([p[i] for p in out.parts]) for i in range(4))
    return Tracks(np.array(out.frames), np.array([r.marker_id for r in rois]), x, y, d, fl)


def track(
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    threshold_dn: float = 10.0,
    method: str = "binary",
    chunk: int = 128,
    saturation_dn: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Binarised-moment [Eqs. (3.7)–(3.11)] or intensity-weighted centroids in every ROI.

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        Frame index and frame (8- or 16-bit grey).
    rois : list of Roi
        One region of interest per marker.
    threshold_dn : float
        Binarisation level θ in DN [Eq. (3.7)].
    method : {"binary", "weighted", "ellipse"}
        Binarised moments [Eqs. (3.8)–(3.11)], grey-value-weighted centroid above θ, or
        the centre of the ellipse fitted to the iso-contour at θ (:mod:`twin.tracking.
        ellipse`; flags and diameters from the binarised moments).
    chunk : int
        Frames processed together.
    saturation_dn : int, optional
        Level at which a pixel is saturated (``Sensor.saturation_dn`` of the scene that
        made the frames); default the full scale of the frames' type (255 or 65535).
    progress : callable, optional
        Called with the number of frames finished in each chunk.

    Returns
    -------
    Tracks
        Flagged samples (lost, saturated, touching the ROI border, or with an area more
        than 30 % off the first good frame's) are NaN in x/y; the flag says why.
    """
    if method not in ("binary", "weighted", "ellipse"):
        raise TwinError(f"--method: {method!r} is not 'binary', 'weighted' or 'ellipse'")
    by_size: dict[tuple[int, int], list[int]] = {}
    for i, r in enumerate(rois):
        by_size.setdefault((r.height, r.width), []).append(i)
    groups = [np.array(v) for v in by_size.values()]
    table = roi_table(rois)

    def measured() -> Iterable[tuple[list[int], tuple[np.ndarray, ...]]]:
        seen: set[tuple[int, ...]] = set()
        for buf in _chunks(frames, chunk):
            _check_fit(buf, rois, seen)
            imgs = [f for _, f in buf]
            sat = saturation_level(imgs[0].dtype, saturation_dn)
            res = measure_binary(imgs, table, threshold_dn, sat) if method == "binary" else None
            if res is None:
                res = _numpy_moments(imgs, rois, groups, threshold_dn, method, sat)
            yield [k for k, _ in buf], res

    return collect_tracks(measured(), rois, progress)


def _chunks(
    frames: Iterable[tuple[int, np.ndarray]], size: int
) -> Iterable[list[tuple[int, np.ndarray]]]:
    buf: list[tuple[int, np.ndarray]] = []
    for item in frames:
        buf.append(item)
        if len(buf) >= size:
            yield buf
            buf = []
    if buf:
        yield buf


def tracked_by_dic(scene: Scene) -> bool:
    """Whether a scene's frames are tracked by DIC: every marker a printed target (ch. 4);
    otherwise all of them by binarised moments."""
    return all(m.kind == "printed" for m in scene.markers)


def track_scene_frames(
    scene: Scene,
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    threshold_dn: float = 10.0,
    method: str = "binary",
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Track a scene's frames the way its markers need: DIC for printed targets (ch. 4),
    binarised moments (or ``method``) for corner cubes and LEDs."""
    if tracked_by_dic(scene):
        from twin.tracking.dic import DicOptions, track_dic
        from twin.tracking.rois import ROI_MARGIN_PX

        # the subset is the target's own image: the ROI less its margin
        inner = [
            Roi(
                r.marker_id,
                r.x0 + ROI_MARGIN_PX,
                r.y0 + ROI_MARGIN_PX,
                r.width - 2 * ROI_MARGIN_PX,
                r.height - 2 * ROI_MARGIN_PX,
            )
            for r in rois
        ]
        opts = DicOptions(saturation_dn=scene.sensor.saturation_dn)
        return track_dic(frames, inner, options=opts)
    return track(
        frames,
        rois,
        threshold_dn=threshold_dn,
        method=method,
        saturation_dn=scene.sensor.saturation_dn,
        progress=progress,
    )
