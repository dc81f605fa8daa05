"""The subsets DIC tracks in an ROI: one centred on it, or a grid of them.

A :class:`Facet` is a square subset of the reference frame (its id, corner and side);
:func:`roi_facet` centres one on an ROI, :func:`roi_facets` lays a grid ``step`` px apart
(point ids ROI · 1000 + k, row-major) — the layout :mod:`twin.tracking.dic` tracks — and
:func:`median_outliers` tests each grid subset against its neighbours.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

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


#: Grids of at least this many subsets get the neighbour test of :func:`median_outliers`.
MIN_GRID_FOR_MEDIAN_TEST = 9


def grid_neighbours(
    facets: list[Facet], groups: list[int], *, min_members: int = MIN_GRID_FOR_MEDIAN_TEST
) -> list[np.ndarray]:
    """Each subset's neighbours in its grid: the subsets of its group (ROI) within 1.5
    grid steps (the 8-neighbourhood); none for groups of fewer than ``min_members``
    subsets.

    Parameters
    ----------
    facets : list of Facet
        The subsets.
    groups : list of int
        The group of each.
    min_members : int
        Smallest group that gets neighbours (the median test's 9 by default;
        reliability-guided propagation asks for 2).

    Returns
    -------
    list of ndarray
        Indices into ``facets``.
    """
    out = [np.zeros(0, int) for _ in facets]
    centres = np.array([f.centre for f in facets], float).reshape(-1, 2)
    for g in set(groups):
        idx = np.flatnonzero(np.asarray(groups) == g)
        if len(idx) < max(min_members, 2):
            continue
        dist = np.hypot(*(centres[idx, None, :] - centres[None, idx, :]).transpose(2, 0, 1))
        step = dist[dist > 0].min()
        for a, i in enumerate(idx):
            out[i] = idx[(dist[a] > 0) & (dist[a] <= 1.5 * step)]
    return out


def median_outliers(
    d_px: np.ndarray, neighbours: list[np.ndarray], *, eps_px: float = 0.1, limit: float = 2.0
) -> np.ndarray:
    """The normalised median test of Westerweel & Scarano (2005): a sample whose
    displacement differs from its neighbours' median by more than ``limit`` times their
    own median spread (+ ``eps_px``, the noise floor) on either axis is an outlier — a false
    match that its own correlation did not reveal. Real deformation moves neighbours
    together and passes. Needs three valid neighbours; NaN samples are never outliers.

    Parameters
    ----------
    d_px : (T, F, 2) ndarray
        Displacements (NaN where flagged).
    neighbours : list of ndarray
        :func:`grid_neighbours`.
    eps_px, limit : float
        The test's noise floor (px) and threshold (0.1 px and 2, as published).

    Returns
    -------
    (T, F) ndarray of bool

    References
    ----------
    .. [1] J. Westerweel and F. Scarano, Universal outlier detection for PIV data, Exp.
       Fluids 39, 1096–1100, 2005.
    """
    out = np.zeros(d_px.shape[:2], bool)
    for i, nb in enumerate(neighbours):
        if len(nb) < 3:
            continue
        around = d_px[:, nb]  # (T, k, 2)
        enough = np.isfinite(around[..., 0]).sum(axis=1) >= 3
        if not enough.any():
            continue
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN frames: not tested
            med = np.nanmedian(around, axis=1)
            spread = np.nanmedian(np.abs(around - med[:, None]), axis=1)
            r = np.abs(d_px[:, i] - med) / (spread + eps_px)
        out[:, i] = enough & np.isfinite(d_px[:, i, 0]) & (np.nan_to_num(r).max(axis=1) > limit)
    return out


def rigid_outliers(
    displacement_px: np.ndarray, members: list[str | None], tolerance_px: float
) -> np.ndarray:
    """(T, N) True where a subset of a declared rigid group moves more than
    ``tolerance_px`` from its group's median displacement in that frame — a member that a
    false match (a look-alike one spacing away) took apart from the targets it moves with.
    A group of two flags both when they disagree by more than twice the tolerance (which
    of them is wrong cannot be told); subsets of no group (None) are never flagged.

    Parameters
    ----------
    displacement_px : (T, N, 2) ndarray
        Every subset's displacement per frame (NaN where not measured).
    members : list of str or None
        Each subset's group.
    tolerance_px : float
        How far a member may move from its group's median.
    """
    d = np.asarray(displacement_px, float)
    out = np.zeros(d.shape[:2], bool)
    for name in sorted({m for m in members if m is not None}):
        idx = [i for i, m in enumerate(members) if m == name]
        if len(idx) < 2:
            continue
        g = d[:, idx]
        seen = np.isfinite(g).all(axis=2)
        with warnings.catch_warnings():  # a frame with no valid member: no median
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(np.where(seen[..., None], g, np.nan), axis=1, keepdims=True)
        dev = np.hypot(*np.moveaxis(g - med, 2, 0))
        out[:, idx] |= seen & (dev > tolerance_px) & (seen.sum(axis=1, keepdims=True) >= 2)
    return out
