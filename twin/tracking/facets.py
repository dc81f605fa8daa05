"""The subsets DIC tracks in an ROI: one centred on it, or a grid of them.

A :class:`Facet` is a square subset of the reference frame (its id, corner and side);
:func:`roi_facet` centres one on an ROI, :func:`roi_facets` lays a grid ``step`` px apart
(point ids ROI · 1000 + k, row-major) — the layout :mod:`twin.tracking.dic` tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

from twin.errors import TwinError
from twin.tracking.rois import Roi


@dataclass(frozen=True)
class Facet:
    """A square subset: its id and the top-left corner and size (px) in the reference."""

    marker_id: int
    x0: int
    y0: int
    size: int
    search_px: int | None = None  # this subset's own search range (else the options')

    @property
    def centre(self) -> tuple[int, int]:
        return self.x0 + self.size // 2, self.y0 + self.size // 2


def roi_facet(roi: Roi, subset_px: int | None) -> Facet:
    """The subset of an ROI: centred on the ROI's centre pixel, the ROI's own
    ``subset_px``, else ``subset_px``, else the ROI's shorter side made odd, wide; the
    ROI's own ``search_px`` kept."""
    short = min(roi.width, roi.height)
    size = roi.subset_px or subset_px or (short - (1 - short % 2))
    cx, cy = roi.x0 + (roi.width - 1) // 2, roi.y0 + (roi.height - 1) // 2
    return Facet(roi.marker_id, cx - size // 2, cy - size // 2, size, roi.search_px)


#: Point ids of a grid: ROI marker_id × GRID_ID_BASE + the subset's row-major index.
GRID_ID_BASE = 1000
#: Subset side of a grid when neither the ROI nor the options give one (px).
GRID_SUBSET_PX = 21


def roi_facets(roi: Roi, subset_px: int | None, step_px: int | None) -> list[Facet]:
    """The subsets of an ROI: one at its centre (:func:`roi_facet`), or — with a step
    (the ROI's own ``step_px``, else ``step_px``) — a grid of subsets ``step`` px apart,
    centred in the ROI and inside it, with ids ``marker_id · 1000 + k`` (k row-major)."""
    step = roi.step_px or step_px
    if step is None:
        return [roi_facet(roi, subset_px)]
    short = min(roi.width, roi.height)
    size = roi.subset_px or subset_px or min(GRID_SUBSET_PX, short - (1 - short % 2))
    if size > short:
        raise TwinError(f"ROI {roi.marker_id}: a {size} px subset does not fit its {short} px")

    def centres(origin: int, length: int) -> list[int]:
        n = (length - size) // step + 1
        start = origin + size // 2 + ((length - size) - (n - 1) * step) // 2
        return [start + i * step for i in range(n)]

    grid = [(x, y) for y in centres(roi.y0, roi.height) for x in centres(roi.x0, roi.width)]
    if len(grid) > GRID_ID_BASE:
        raise TwinError(f"ROI {roi.marker_id}: {len(grid)} subsets (at most 1000: raise --step)")
    base = roi.marker_id * GRID_ID_BASE
    return [
        Facet(base + k, x - size // 2, y - size // 2, size, roi.search_px)
        for k, (x, y) in enumerate(grid)
    ]
