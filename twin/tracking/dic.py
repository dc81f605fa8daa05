"""Digital image correlation of printed targets (ch. 4): ZNCC with sub-pixel refinement.

Each facet (a square patch of the reference frame around a target) is searched for in
later frames within ±search px by zero-normalised cross-correlation (OpenCV's
``TM_CCOEFF_NORMED``); the correlation peak, refined by a quadratic fit, starts an
inverse-compositional Gauss–Newton iteration (translation, with the facet's mean and
contrast normalised as ZNCC does, so daylight changes do not bias it) that converges to
the sub-pixel shift. Forward against the reference frame.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from twin.errors import TwinError
from twin.tracking.centroid import LOST
from twin.tracking.rois import Roi
from twin.tracking.tracks import Tracks


@dataclass(frozen=True)
class Facet:
    """A facet: its id and the top-left corner and size (px) in the reference frame."""

    marker_id: int
    x0: int
    y0: int
    size: int


def subpixel_peak(corr: np.ndarray) -> tuple[float, float, float]:
    """Location (x, y) and value of the maximum of ``corr`` refined by a quadratic fit
    over the 3×3 neighbourhood (separable parabolas); integer location at the border."""
    _, vmax, _, (ix, iy) = cv2.minMaxLoc(corr)
    x, y = float(ix), float(iy)
    if 0 < ix < corr.shape[1] - 1:
        left, c, right = corr[iy, ix - 1], corr[iy, ix], corr[iy, ix + 1]
        den = left - 2 * c + right
        if den < 0:
            x += 0.5 * (left - right) / den
    if 0 < iy < corr.shape[0] - 1:
        u, c, d = corr[iy - 1, ix], corr[iy, ix], corr[iy + 1, ix]
        den = u - 2 * c + d
        if den < 0:
            y += 0.5 * (u - d) / den
    return x, y, float(vmax)


def dic_displacements(
    reference: np.ndarray,
    frames: Iterable[np.ndarray],
    facets: list[Facet],
    *,
    search_px: int = 8,
    min_correlation: float = 0.6,
) -> tuple[np.ndarray, np.ndarray]:
    """Displacement (dx, dy) in px of every facet in every frame against the reference.

    Parameters
    ----------
    reference : (H, W) ndarray
        The reference frame.
    frames : iterable of (H, W) ndarray
        Frames to correlate.
    facets : list of Facet
        Square patches of the reference.
    search_px : int
        Integer search range ± around the facet's reference position.
    min_correlation : float
        Least ZNCC peak accepted.

    Returns
    -------
    d_px : (T, F, 2) ndarray
        NaN where the correlation peak is below ``min_correlation`` (occlusion, lost).
    score : (T, F) ndarray
        The peak ZNCC value.

    References
    ----------
    .. [1] B. Pan, K. Qian, H. Xie and A. Asundi, "Two-dimensional digital image correlation
       for in-plane displacement and strain measurement: a review", Meas. Sci. Technol. 20,
       062001, 2009.
    """
    ref = np.asarray(reference, np.float32)
    h, w = ref.shape
    templates = []
    for f in facets:
        inside = (
            f.x0 - search_px >= 0
            and f.y0 - search_px >= 0
            and f.x0 + f.size + search_px <= w
            and f.y0 + f.size + search_px <= h
        )
        if not inside:
            raise TwinError(
                f"facet of marker {f.marker_id}: facet ± search window leaves the {w}×{h} frame"
            )
        templates.append(ref[f.y0 : f.y0 + f.size, f.x0 : f.x0 + f.size])
    out_rows, score_rows = [], []
    for frame in frames:
        out = np.full((len(facets), 2), np.nan)
        score = np.zeros(len(facets))
        img = np.asarray(frame, np.float32)
        for j, (f, tpl) in enumerate(zip(facets, templates, strict=True)):
            win = img[
                f.y0 - search_px : f.y0 + f.size + search_px,
                f.x0 - search_px : f.x0 + f.size + search_px,
            ]
            if not float(tpl.std()) > 0:  # a featureless facet correlates with nothing
                continue
            corr = np.nan_to_num(cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED), nan=-1.0)
            x, y, v = subpixel_peak(corr)
            score[j] = v
            if v >= min_correlation:
                out[j] = refine_translation(
                    img, tpl, f.x0 + x - search_px, f.y0 + y - search_px
                ) - (f.x0, f.y0)
        out_rows.append(out)
        score_rows.append(score)
    return np.array(out_rows), np.array(score_rows)


def _zn(a: np.ndarray) -> np.ndarray:
    a = a - a.mean()
    sd = a.std()
    return a / sd if sd > 0 else a


def refine_translation(
    image: np.ndarray, template: np.ndarray, x: float, y: float, *, iterations: int = 8
) -> np.ndarray:
    """Sub-pixel position of ``template`` in ``image`` by inverse-compositional Gauss–Newton.

    Parameters
    ----------
    image : (H, W) ndarray
        The frame searched.
    template : (h, w) ndarray
        The reference facet.
    x, y : float
        Start: the top-left corner from the integer/parabolic correlation peak.
    iterations : int
        Largest number of Gauss–Newton steps.

    Returns
    -------
    (2,) ndarray
        Top-left corner (x, y), with the facet's mean and contrast normalised as ZNCC does.

    References
    ----------
    .. [1] S. Baker and I. Matthews, "Lucas-Kanade 20 years on: a unifying framework",
       Int. J. Comput. Vis. 56(3), 221–255, 2004.
    """
    t = _zn(np.asarray(template, np.float64))
    gy, gx = np.gradient(t)
    jac = np.stack([gx.ravel(), gy.ravel()], axis=1)
    hess = jac.T @ jac
    if not np.isfinite(hess).all() or np.linalg.cond(hess) > 1e12:
        # no texture in one direction at least (blank, saturated or a pure edge):
        # the translation is not determined, so no position (the caller flags it lost)
        return np.array([np.nan, np.nan])
    hess_inv = np.linalg.inv(hess)
    size = template.shape[::-1]
    p = np.array([x, y], float)
    for _ in range(iterations):
        m = np.float64([[1, 0, p[0]], [0, 1, p[1]]])
        warped = cv2.warpAffine(
            np.asarray(image, np.float32),
            m,
            size,
            flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REPLICATE,
        )
        err = _zn(warped.astype(np.float64)) - t
        dp = hess_inv @ (jac.T @ err.ravel())
        p -= dp
        if np.abs(dp).max() < 1e-4:
            break
    return p


def track_dic(
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    margin_px: int = 12,
    facet_scale: float = 0.8,
) -> Tracks:
    """Track every ROI by DIC against the first frame.

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        Frame index and frame.
    rois : list of Roi
        One region per target.
    margin_px : int
        The facet is ``facet_scale`` × (ROI − 2·margin), searched ±margin/2 px.
    facet_scale : float
        Facet size as a fraction of the ROI's inner square.

    Returns
    -------
    Tracks
        Facet centres in frame pixels (NaN and flagged LOST when the correlation is lost).
    """
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise TwinError("no frames to track")
    k0, ref = first
    facets = []
    for r in rois:
        size = max(8, round(facet_scale * (min(r.width, r.height) - 2 * margin_px)))
        facets.append(
            Facet(r.marker_id, r.x0 + (r.width - size) // 2, r.y0 + (r.height - size) // 2, size)
        )
    idx = [k0]

    def rest() -> Iterator[np.ndarray]:
        yield ref
        for k, f in frames:
            idx.append(k)
            yield f

    d, _ = dic_displacements(ref, rest(), facets, search_px=margin_px // 2)
    cx = np.array([f.x0 + (f.size - 1) / 2 for f in facets])
    cy = np.array([f.y0 + (f.size - 1) / 2 for f in facets])
    lost = np.isnan(d[..., 0])
    return Tracks(
        np.array(idx),
        np.array([f.marker_id for f in facets]),
        cx + d[..., 0],
        cy + d[..., 1],
        np.full(lost.shape, np.nan),
        np.where(lost, LOST, 0),
    )
