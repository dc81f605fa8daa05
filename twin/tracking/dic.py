"""Subset digital image correlation (printed targets, ch. 4, and natural features in real
footage): integer ZNCC search around the previous displacement, then IC-GN on a bicubic
B-spline interpolant (:mod:`twin.tracking.icgn`), with a flag for every reason a sample
cannot be believed.

Per subset and frame:

1. the guess is the previous frame's displacement (so a search window never limits the
   motion, only the motion *between* frames), refined by an integer ZNCC search of
   ±``search_px`` around it (OpenCV ``TM_CCOEFF_NORMED``); a peak on the window's edge is
   searched again in a window three times as wide and flagged ``search_edge`` if it stays
   there;
2. a second correlation peak (outside the main peak's basin) nearly as high as the first
   (≥ ``ambiguity`` of it) flags ``ambiguous`` (periodic texture: stripes, railings);
3. IC-GN from the integer peak gives the sub-pixel displacement; a ZNCC below
   ``min_zncc`` flags ``low_correlation``, a subset with more than 2 % of its pixels at
   the saturation level flags ``saturated``;
4. a subset whose gradient matrix is nearly singular (an edge: smaller over larger
   eigenvalue below ``min_conditioning``) flags ``ill_conditioned``; the axis along the
   edge is NaN (unobservable), the one across it is kept when the edge lies within 20° of
   an image axis.

``reference="first"`` correlates every frame with the first; ``"incremental"`` keeps the
reference subset until its ZNCC drops below ``update_below`` and then takes the current
frame at the tracked position as the new reference (drift only at those updates).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace

import cv2
import numpy as np

from twin.errors import TwinError
from twin.tracking.centroid import (
    AMBIGUOUS,
    ILL_CONDITIONED,
    LOST,
    LOW_CORRELATION,
    SATURATED,
    SEARCH_EDGE,
)
from twin.tracking.icgn import ReferenceSubset, reference_subset, register
from twin.tracking.rois import Roi
from twin.tracking.tracks import Tracks

#: A subset with more than this fraction of its pixels at the saturation level is flagged
#: (a few clipped pixels among hundreds barely move the match; a clipped patch does).
SATURATED_FRACTION = 0.02
#: cos 20°: an edge this close to an image axis leaves the other axis observable.
_AXIS_ALIGNED = float(np.cos(np.radians(20.0)))


@dataclass(frozen=True)
class DicOptions:
    """Settings of :func:`track_dic` (the ``twin track --method dic`` options)."""

    subset_px: int | None = None  # odd; default the ROI's shorter side (made odd)
    search_px: int = 10
    reference: str = "first"  # or "incremental"
    min_zncc: float = 0.8
    ambiguity: float = 0.95
    min_conditioning: float = 0.05
    update_below: float = 0.95
    saturation_dn: int | None = None  # default the full scale of the frames

    def check(self) -> None:
        """Raise a one-line TwinError naming the bad option."""
        if self.subset_px is not None and (self.subset_px < 5 or self.subset_px % 2 == 0):
            raise TwinError(f"--subset-px: must be odd and >= 5 (got {self.subset_px})")
        if self.search_px < 1:
            raise TwinError(f"--search-px: must be >= 1 (got {self.search_px})")
        if self.reference not in ("first", "incremental"):
            raise TwinError(f"--reference: {self.reference!r} is not 'first' or 'incremental'")
        if not 0 < self.min_zncc < 1:
            raise TwinError(f"--min-zncc: must be in (0, 1) (got {self.min_zncc:g})")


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


def _search(
    image: np.ndarray, template: np.ndarray, cx: int, cy: int, radius: int
) -> tuple[int, int, float, bool, np.ndarray, tuple[int, int]] | None:
    """Integer ZNCC search of ``template`` (centred at cx, cy ± radius): (dx, dy) of the
    best peak from (cx, cy), its value, whether it sits on the window's edge, the
    correlation surface and the peak's index in it."""
    h, w = image.shape
    half = template.shape[0] // 2
    xa, ya = max(cx - half - radius, 0), max(cy - half - radius, 0)
    xb, yb = min(cx + half + radius + 1, w), min(cy + half + radius + 1, h)
    if xb - xa < template.shape[1] or yb - ya < template.shape[0]:
        return None
    win = np.asarray(image[ya:yb, xa:xb], np.float32)
    corr = np.nan_to_num(cv2.matchTemplate(win, template, cv2.TM_CCOEFF_NORMED), nan=-1.0)
    _, best, _, (ix, iy) = cv2.minMaxLoc(corr)
    edge = ix in (0, corr.shape[1] - 1) or iy in (0, corr.shape[0] - 1)
    return xa + ix + half - cx, ya + iy + half - cy, float(best), edge, corr, (ix, iy)


def _basin(line: np.ndarray, i: int) -> int:
    """How far the correlation falls monotonically from its peak at i along a line: the
    distance to the first local minimum on either side (the main peak's own width)."""
    r = 0
    for step in (1, -1):
        j = i
        while 0 <= j + step < len(line) and line[j + step] < line[j]:
            j += step
        r = max(r, abs(j - i))
    return max(r, 1)


def _second_peak(corr: np.ndarray, peak: tuple[int, int], axis: str | None) -> float:
    """The highest correlation outside the main peak's basin: anywhere, or (for a subset
    textured in one direction only) along the observable axis only ("x" or "y")."""
    ix, iy = peak
    rx, ry = _basin(corr[iy], ix), _basin(corr[:, ix], iy)
    if axis == "x":
        line = corr[iy].copy()
        line[max(ix - rx, 0) : ix + rx + 1] = -1.0
        return float(line.max())
    if axis == "y":
        line = corr[:, ix].copy()
        line[max(iy - ry, 0) : iy + ry + 1] = -1.0
        return float(line.max())
    masked = corr.copy()
    masked[max(iy - ry, 0) : iy + ry + 1, max(ix - rx, 0) : ix + rx + 1] = -1.0
    return float(masked.max())


@dataclass
class _State:
    """One subset's tracking state: reference, accumulated offset, last displacement."""

    facet: Facet
    subset: ReferenceSubset | None
    template: np.ndarray | None
    offset: tuple[float, float] = (0.0, 0.0)  # reference centre − first reference centre
    last: tuple[float, float] = (0.0, 0.0)  # last valid displacement from the reference


def _reference(image: np.ndarray, facet: Facet, x: int, y: int) -> tuple:
    half = facet.size // 2
    sub = reference_subset(image, x, y, half)
    tpl = None
    if sub is not None:
        tpl = np.asarray(image[y - half : y + half + 1, x - half : x + half + 1], np.float32)
    return sub, tpl


def _sample(
    st: _State, image: np.ndarray, opt: DicOptions, full_scale: int
) -> tuple[float, float, int, float]:
    """(dx, dy) from the first reference, flags and ZNCC of one subset in one frame."""
    sub, tpl = st.subset, st.template
    if sub is None or tpl is None:
        return np.nan, np.nan, LOST, 0.0
    cx, cy = sub.centre
    gx, gy = round(st.last[0]), round(st.last[1])
    radius = st.facet.search_px or opt.search_px
    found = _search(image, tpl, cx + gx, cy + gy, radius)
    if found is not None and found[3]:
        wide = _search(image, tpl, cx + gx, cy + gy, 3 * radius)
        found = wide if wide is not None else found
    if found is None:
        return np.nan, np.nan, LOST, 0.0
    ix, iy, best, at_edge, corr, peak = found
    observable = None
    if sub.conditioning < opt.min_conditioning:
        ax, ay = abs(sub.weak_axis[0]), abs(sub.weak_axis[1])
        observable = "y" if ax >= _AXIS_ALIGNED else "x" if ay >= _AXIS_ALIGNED else None
    if observable == "x":  # only the observable axis can sit on the window's edge
        at_edge = peak[0] in (0, corr.shape[1] - 1)
    elif observable == "y":
        at_edge = peak[1] in (0, corr.shape[0] - 1)
    flags = SEARCH_EDGE if at_edge else 0
    if sub.conditioning >= opt.min_conditioning or observable is not None:
        second = _second_peak(corr, peak, observable)
        if best > 0 and second >= opt.ambiguity * best:
            flags |= AMBIGUOUS
    # along an edge the search's integer offset is arbitrary: stay where the subset was
    guess = (gx if observable == "y" else gx + ix, gy if observable == "x" else gy + iy)
    if abs(guess[0] - st.last[0]) <= 1 and abs(guess[1] - st.last[1]) <= 1:
        guess = st.last  # the last sub-pixel solution is the closer start (fewer steps)
    reg = register(image, sub, guess, only=observable)
    if not reg.inside:
        return np.nan, np.nan, LOST, 0.0
    if not (np.isfinite(reg.u) and np.isfinite(reg.v)):
        return np.nan, np.nan, flags | LOW_CORRELATION, 0.0
    if reg.zncc < opt.min_zncc:
        flags |= LOW_CORRELATION
    half = sub.half
    x, y = round(cx + reg.u), round(cy + reg.v)
    patch = image[max(y - half, 0) : y + half + 1, max(x - half, 0) : x + half + 1]
    sat = full_scale if opt.saturation_dn is None else opt.saturation_dn
    if patch.size and (patch >= sat).mean() > SATURATED_FRACTION:
        flags |= SATURATED
    u, v = reg.u + st.offset[0], reg.v + st.offset[1]
    if sub.conditioning < opt.min_conditioning:
        flags |= ILL_CONDITIONED
        ax, ay = abs(sub.weak_axis[0]), abs(sub.weak_axis[1])
        if ax >= _AXIS_ALIGNED:
            u = np.nan  # an edge along x: the motion along x is not observable
        elif ay >= _AXIS_ALIGNED:
            v = np.nan
        else:
            u = v = np.nan
        others = flags & ~ILL_CONDITIONED
        return (np.nan, np.nan, flags, reg.zncc) if others else (u, v, flags, reg.zncc)
    if flags:
        return np.nan, np.nan, flags, reg.zncc
    st.last = (reg.u, reg.v)
    if opt.reference == "incremental" and reg.zncc < opt.update_below:
        _rebase(st, image, reg.u, reg.v)
    return u, v, flags, reg.zncc


def _rebase(st: _State, image: np.ndarray, u: float, v: float) -> None:
    """Take the current frame at the tracked position as the new reference subset."""
    cx, cy = st.subset.centre
    x, y = round(cx + u), round(cy + v)
    sub, tpl = _reference(image, st.facet, x, y)
    if sub is not None:
        st.offset = (st.offset[0] + x - cx, st.offset[1] + y - cy)
        st.last = (u - (x - cx), v - (y - cy))
        st.subset, st.template = sub, tpl


def dic_displacements(
    reference: np.ndarray,
    frames: Iterable[np.ndarray],
    facets: list[Facet],
    *,
    options: DicOptions | None = None,
    search_px: int | None = None,
    min_correlation: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement (dx, dy) in px of every subset in every frame from the reference.

    Parameters
    ----------
    reference : (H, W) ndarray
        The reference frame.
    frames : iterable of (H, W) ndarray
        Frames to correlate.
    facets : list of Facet
        Square subsets of the reference (odd sizes are centred exactly).
    options : DicOptions, optional
        Search, thresholds and reference strategy.
    search_px, min_correlation : optional
        Shorthands for ``options.search_px`` and ``options.min_zncc``.

    Returns
    -------
    d_px : (T, F, 2) ndarray
        NaN where a flag rejects the sample (an ill-conditioned subset keeps the axis
        across its edge).
    score : (T, F) ndarray
        ZNCC at the solution.
    flags : (T, F) ndarray of int
        Reason flags (:data:`twin.tracking.centroid.FLAG_NAMES`).

    References
    ----------
    .. [1] B. Pan, K. Li and W. Tong, Exp. Mech. 53, 1277–1289, 2013 (IC-GN).
    """
    opt = options or DicOptions()
    if search_px is not None:
        opt = replace(opt, search_px=int(search_px))
    if min_correlation is not None:
        opt = replace(opt, min_zncc=float(min_correlation))
    opt.check()
    ref = np.asarray(reference)
    full_scale = 255 if ref.dtype == np.uint8 else 65535
    states = [_State(f, *_reference(ref, f, *f.centre)) for f in facets]
    d_rows, s_rows, f_rows = [], [], []
    for frame in frames:
        img = np.asarray(frame)
        row = [_sample(st, img, opt, full_scale) for st in states]
        d_rows.append([(r[0], r[1]) for r in row])
        f_rows.append([r[2] for r in row])
        s_rows.append([r[3] for r in row])
    n = len(facets)
    shape = (len(d_rows), n)
    return (
        np.array(d_rows, float).reshape(*shape, 2),
        np.array(s_rows, float).reshape(shape),
        np.array(f_rows, int).reshape(shape),
    )


def roi_facet(roi: Roi, subset_px: int | None) -> Facet:
    """The subset of an ROI: centred on the ROI's centre pixel, the ROI's own
    ``subset_px``, else ``subset_px``, else the ROI's shorter side made odd, wide; the
    ROI's own ``search_px`` kept."""
    short = min(roi.width, roi.height)
    size = roi.subset_px or subset_px or (short - (1 - short % 2))
    cx, cy = roi.x0 + (roi.width - 1) // 2, roi.y0 + (roi.height - 1) // 2
    return Facet(roi.marker_id, cx - size // 2, cy - size // 2, size, roi.search_px)


def track_dic(
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    options: DicOptions | None = None,
) -> Tracks:
    """Track every ROI by subset DIC (see the module's description).

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        Frame index and frame.
    rois : list of Roi
        One region per target; its subset is centred on the ROI.
    options : DicOptions, optional
        Subset size, search range, reference strategy, thresholds.

    Returns
    -------
    Tracks
        Subset centres in frame pixels; flagged samples NaN (the observable axis of an
        ill-conditioned subset kept), the flag says why.
    """
    opt = options or DicOptions()
    opt.check()
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise TwinError("no frames to track")
    k0, ref = first
    facets = [roi_facet(r, opt.subset_px) for r in rois]
    idx = [k0]

    def rest() -> Iterator[np.ndarray]:
        yield ref
        for k, f in frames:
            idx.append(k)
            yield f

    d, _, flags = dic_displacements(ref, rest(), facets, options=opt)
    cx = np.array([f.centre[0] for f in facets], float)
    cy = np.array([f.centre[1] for f in facets], float)
    return Tracks(
        np.array(idx),
        np.array([f.marker_id for f in facets]),
        cx + d[..., 0],
        cy + d[..., 1],
        np.full(flags.shape, np.nan),
        flags,
    )
