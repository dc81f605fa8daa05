"""Marker centroids by binarisation and image moments, Eqs. (2.9)–(2.11) and (3.7)–(3.11).

Pure functions on stacks of regions of interest (ROIs), vectorised over frames and markers.
Coordinates are ROI pixels with the origin at the top-left pixel's centre (the image
convention of :mod:`twin.optics.camera`); add the ROI's offset for frame coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Reason flags of a tracked sample (bit mask; 0 = good).
OK, LOST, SATURATED, AT_EDGE, SIZE_JUMP = 0, 1, 2, 4, 8
#: DIC's own reasons (twin.tracking.dic): correlation below the threshold, best match on
#: the search window's edge, a subset with texture in one direction only (an edge), and a
#: second correlation peak nearly as high as the first (periodic texture).
LOW_CORRELATION, SEARCH_EDGE, ILL_CONDITIONED, AMBIGUOUS = 16, 32, 64, 128
#: A grid subset whose displacement its neighbours contradict (the normalised median test,
#: twin.tracking.facets.median_outliers): a false match its own correlation did not show.
INCONSISTENT = 256
FLAG_NAMES = {
    LOST: "lost",
    SATURATED: "saturated",
    AT_EDGE: "at_roi_edge",
    SIZE_JUMP: "size_jump",
    LOW_CORRELATION: "low_correlation",
    SEARCH_EDGE: "search_edge",
    ILL_CONDITIONED: "ill_conditioned",
    AMBIGUOUS: "ambiguous",
    INCONSISTENT: "inconsistent",
}


@dataclass(frozen=True)
class Moments:
    """Binary moments of a stack of ROIs (any leading shape)."""

    m00: np.ndarray
    m10: np.ndarray
    m01: np.ndarray

    @property
    def centroid(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) = (M10/M00, M01/M00), Eq. (3.7); NaN where nothing is bright."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.m10 / self.m00, self.m01 / self.m00

    @property
    def equivalent_diameter(self) -> np.ndarray:
        """Φ = 2·sqrt(M00/π) = 1.128·sqrt(M00), Eq. (3.8), in pixels."""
        return 2.0 * np.sqrt(self.m00 / np.pi)


def binary_moments(rois: np.ndarray, threshold_dn: float) -> Moments:
    """Moments M00, M10, M01 of B = [I > θ] over the last two axes, Eqs. (2.9)–(2.10).

    Parameters
    ----------
    rois : (..., H, W) array
        Image regions (any integer or float type).
    threshold_dn : float
        Binarisation threshold θ (the thesis used θ = 10 on 8-bit frames).
    """
    b = np.asarray(rois) > threshold_dn
    h, w = b.shape[-2:]
    rows = b.sum(axis=-1, dtype=np.int64)  # (..., H): bright pixels per row
    cols = b.sum(axis=-2, dtype=np.int64)  # (..., W)
    m00 = rows.sum(axis=-1).astype(float)
    m10 = cols @ np.arange(w, dtype=np.float64)
    m01 = rows @ np.arange(h, dtype=np.float64)
    return Moments(m00, m10, m01)


def weighted_centroid(rois: np.ndarray, background: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Intensity-weighted centroid Σ x (I − b)⁺ / Σ (I − b)⁺ over the last two axes.

    Parameters
    ----------
    rois : (..., H, W) ndarray
        Grey values.
    background : float
        Level b subtracted (and clipped at 0) first.

    Returns
    -------
    x, y : (...) ndarray
        Column and row of the centroid in ROI pixels (NaN where nothing is above b).
    """
    img = np.clip(np.asarray(rois, dtype=np.float64) - background, 0.0, None)
    h, w = img.shape[-2:]
    total = img.sum(axis=(-2, -1))
    with np.errstate(invalid="ignore", divide="ignore"):
        x = img.sum(axis=-2) @ np.arange(w) / total
        y = img.sum(axis=-1) @ np.arange(h) / total
    return x, y


def quality_flags(
    rois: np.ndarray, threshold_dn: float, moments: Moments, *, saturation: int = 255
) -> np.ndarray:
    """Reason flags per ROI: lost, saturated, or bright pixels on the ROI border.

    Parameters
    ----------
    rois : (..., H, W) ndarray
        Grey values.
    threshold_dn : float
        Binarisation level θ.
    moments : Moments
        The binarised moments of the same ROIs (M00 = 0 is lost).
    saturation : int
        The level at which a pixel stops responding (255 at 8 bits).

    Returns
    -------
    (...) ndarray of int
        Bit mask of LOST, SATURATED and AT_EDGE (the marker clipped by its ROI or merging
        with a neighbour).
    """
    b = np.asarray(rois) > threshold_dn
    flags = np.zeros(moments.m00.shape, dtype=np.int64)
    flags |= np.where(moments.m00 == 0, LOST, 0)
    flags |= np.where((np.asarray(rois) >= saturation).any(axis=(-2, -1)), SATURATED, 0)
    edge = (
        b[..., 0, :].any(-1) | b[..., -1, :].any(-1) | b[..., :, 0].any(-1) | b[..., :, -1].any(-1)
    )
    return flags | np.where(edge, AT_EDGE, 0)


def flag_names(flags: int) -> str:
    """'lost|saturated' etc. for a flag value ('' when good)."""
    return "|".join(name for bit, name in FLAG_NAMES.items() if flags & bit)


def flag_summary(flags: np.ndarray) -> str:
    """How many of the samples each flag hit, worst first: "saturated in 2,400 of 2,400
    frames, at_roi_edge in 12 of 2,400 frames" ('' when no sample is flagged)."""
    flags = np.asarray(flags).ravel()
    n = flags.size
    counts = [(int((flags & bit != 0).sum()), name) for bit, name in FLAG_NAMES.items()]
    return ", ".join(
        f"{name} in {c:,} of {n:,} frames" for c, name in sorted(counts, reverse=True) if c
    )
