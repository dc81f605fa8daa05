"""The integer stage of subset DIC (:mod:`twin.tracking.dic`): a ZNCC search of a template
around a guess, the width of the correlation peak, the best peak outside it (ambiguity),
the template deformed by the last affine warp, a subset's nearest look-alike in its own
reference frame (:class:`LookAlike`) and a whole ROI found as one template
(:func:`group_shift`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from twin.tracking.dic_options import DicOptions
    from twin.tracking.icgn import ReferenceSubset

#: Displacement gradients (|u_x|, |u_y|, |v_x|, |v_y|) below which the search uses the
#: undeformed template.
DEFORMED_SEARCH_GRADIENT = 0.01


def search(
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


def basin_width(line: np.ndarray, i: int) -> int:
    """How far the correlation falls monotonically from its peak at i along a line: the
    distance to the first local minimum on either side (the main peak's own width)."""
    r = 0
    for step in (1, -1):
        j = i
        while 0 <= j + step < len(line) and line[j + step] < line[j]:
            j += step
        r = max(r, abs(j - i))
    return max(r, 1)


def rival_peak(
    corr: np.ndarray, peak: tuple[int, int], axis: str | None
) -> tuple[float, tuple[int, int]]:
    """The highest correlation outside the main peak's basin and its (column, row):
    anywhere, or (for a subset textured in one direction only) along the observable axis
    only ("x" or "y"); (-1, peak) where nothing lies outside."""
    ix, iy = peak
    rx, ry = basin_width(corr[iy], ix), basin_width(corr[:, ix], iy)
    if axis in ("x", "y"):
        line = (corr[iy] if axis == "x" else corr[:, ix]).copy()
        i, r = (ix, rx) if axis == "x" else (iy, ry)
        line[max(i - r, 0) : i + r + 1] = -1.0
        j = int(np.argmax(line))
        return float(line[j]), ((j, iy) if axis == "x" else (ix, j))
    masked = corr.copy()
    masked[max(iy - ry, 0) : iy + ry + 1, max(ix - rx, 0) : ix + rx + 1] = -1.0
    jy, jx = np.unravel_index(int(np.argmax(masked)), masked.shape)
    return float(masked[jy, jx]), (int(jx), int(jy))


def second_peak(corr: np.ndarray, peak: tuple[int, int], axis: str | None) -> float:
    """The highest correlation outside the main peak's basin (:func:`rival_peak`)."""
    return rival_peak(corr, peak, axis)[0]


def search_template(
    patch: np.ndarray, centre: tuple[int, int], half: int, gradients: tuple
) -> np.ndarray:
    """The (2·half + 1)² template the integer search correlates: the reference patch
    around ``centre``, deformed by the last affine solution's displacement gradients
    (u_x, u_y, v_x, v_y) when they are not negligible, so a subset that rotates or
    stretches steadily is still found (undeformed, a 31 px speckle subset was lost past
    ~20° of rotation). Bilinear resampling: the search only needs the integer peak."""
    px, py = centre
    plain = patch[py - half : py + half + 1, px - half : px + half + 1]
    ux, uy, vx, vy = gradients
    a = np.array([[1.0 + ux, uy], [vx, 1.0 + vy]])
    det = np.linalg.det(a)
    if max(abs(g) for g in gradients) < DEFORMED_SEARCH_GRADIENT or det <= 0.1:
        return plain
    a_inv = np.linalg.inv(a)
    size = 2 * half + 1
    shift = np.array([px, py], float) - a_inv @ np.array([half, half], float)
    m = np.hstack([a_inv, shift[:, None]])
    return cv2.warpAffine(
        patch,
        m,
        (size, size),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )


def one_frame_reach_px(radius: int, levels: int) -> int:
    """How far :func:`pyramid_search` follows a subset in one frame: its ±``radius``
    search on the image halved ``levels`` times, ±radius · 2^levels px."""
    return radius * 2**levels


def pyramid_search(
    image: np.ndarray, template: np.ndarray, cx: int, cy: int, radius: int, levels: int
) -> tuple[tuple, float] | None:
    """Where ``template`` went when the ±``radius`` search hit its window's edge: the same
    search on the image and template halved ``L`` times (L = 1 … ``levels``, reaching
    ±radius·2^L), its peak refined at full resolution within ±(2^L + 1) px.

    Returns
    -------
    (found, second) or None
        ``found`` as :func:`search` returns it for the full-resolution refinement (not on
        its window's edge), and ``second``, the best correlation outside the coarse peak's
        basin relative to the coarse peak (ambiguity at the coarse level); None where no
        level has its peak inside its window.
    """
    h, w = image.shape
    half = template.shape[0] // 2
    for level in range(1, levels + 1):
        scale = 2**level
        if template.shape[0] // scale < 5:
            return None
        reach = radius * scale + half + scale
        xa, ya = max(cx - reach, 0), max(cy - reach, 0)
        xb, yb = min(cx + reach + 1, w), min(cy + reach + 1, h)
        crop = np.asarray(image[ya:yb, xa:xb], np.float32)
        tpl = np.asarray(template, np.float32)
        for _ in range(level):
            crop, tpl = cv2.pyrDown(crop), cv2.pyrDown(tpl)
        if crop.shape[0] < tpl.shape[0] or crop.shape[1] < tpl.shape[1]:
            return None
        corr = np.nan_to_num(cv2.matchTemplate(crop, tpl, cv2.TM_CCOEFF_NORMED), nan=-1.0)
        _, best, _, (ix, iy) = cv2.minMaxLoc(corr)
        if ix in (0, corr.shape[1] - 1) or iy in (0, corr.shape[0] - 1):
            continue  # the motion is larger still: try a coarser level
        # the coarse peak's template centre, in full-resolution frame pixels
        px = xa + (ix + tpl.shape[1] / 2) * scale - 0.5
        py = ya + (iy + tpl.shape[0] / 2) * scale - 0.5
        qx, qy = round(px), round(py)
        fine = search(image, template, qx, qy, scale + 1)
        if fine is None or fine[3]:
            continue
        dx, dy = fine[0] + qx - cx, fine[1] + qy - cy
        second = second_peak(corr, (ix, iy), None) / best if best > 0 else 1.0
        return (dx, dy, *fine[2:]), second
    return None


def rival_offsets(
    image: np.ndarray, template: np.ndarray, cx: int, cy: int, reach_px: int, min_zncc: float
) -> np.ndarray:
    """Where, from its own place (cx, cy), a subset's template finds look-alikes in its own
    reference frame: the (dx, dy) of every position within ±``reach_px``, outside the
    region around its own peak where the correlation stays at or above ``min_zncc``, where
    it again reaches ``min_zncc`` — identical printed dots one spacing away, a railing's
    panels, a parapet's edge beyond its own ridge. Empty (0, 2) where nothing looks alike
    (speckle)."""
    none = np.zeros((0, 2))
    found = search(image, template, cx, cy, reach_px)
    if found is None:
        return none
    dx, dy, _, _, corr, (ix, iy) = found
    own = (iy - dy, ix - dx)  # the template's own place in the correlation surface
    alike = (corr >= min_zncc).astype(np.uint8)
    if not alike[own]:
        return none
    _, labels = cv2.connectedComponents(alike, connectivity=8)
    ys, xs = np.nonzero((labels != labels[own]) & (alike > 0))
    return np.column_stack([xs - own[1], ys - own[0]]).astype(float)


def nearest_px(offsets: np.ndarray) -> float:
    """The shortest of (N, 2) offsets, px (``inf`` for none)."""
    return float(np.hypot(*offsets.T).min()) if len(offsets) else float("inf")


#: The farthest a subset's reference frame is searched for a look-alike (px).
MAX_RIVAL_REACH_PX = 512


def subset_rivals(image: np.ndarray, patch: tuple, subset, radius: int, options) -> np.ndarray:
    """:func:`rival_offsets` of a DIC subset in its reference frame, searched four times
    as far as the tracker follows a subset in one frame (:func:`one_frame_reach_px`: a
    jump within that reach explained by a look-alike as another within it puts the
    look-alike at most twice as far; the search goes twice that) and at least 2.5
    subsets.

    Parameters
    ----------
    image : ndarray
        The reference frame.
    patch : (ndarray, (int, int))
        The subset's raw patch and its centre in it.
    subset : ReferenceSubset
        The subset (its half-size and centre).
    radius : int
        Its search range (px).
    options : DicOptions
        ``pyramid_levels`` and ``min_zncc``.

    Returns
    -------
    (N, 2) ndarray
        The look-alikes' (dx, dy) from the subset's centre, px.
    """
    far = 4 * one_frame_reach_px(radius, options.pyramid_levels)
    reach = min(max(far, 5 * subset.half), MAX_RIVAL_REACH_PX)
    tpl = search_template(*patch, subset.half, (0.0, 0.0, 0.0, 0.0))
    return rival_offsets(image, tpl, *subset.centre, reach, options.min_zncc)


#: The farthest a group of subsets is searched for, as one template, once its subsets'
#: own searches ran off their windows (px).
MAX_GROUP_REACH_PX = 256


def group_shift(
    reference: np.ndarray,
    image: np.ndarray,
    box: tuple[int, int, int, int],
    guess: tuple[int, int],
    min_zncc: float,
    ambiguity: float,
) -> tuple[int, int] | None:
    """Where a whole region of the reference frame went: the integer ZNCC peak of the
    region ``box`` = (x0, y0, x1, y1) as one template, searched (by FFT correlation) up to
    its own size, at most :data:`MAX_GROUP_REACH_PX`, around ``guess`` — the start for its
    subsets when the motion outran their own search. None where the peak is on the
    window's edge, below ``min_zncc``, or has a rival at least ``ambiguity`` of it."""
    x0, y0, x1, y1 = box
    reach = min(max(x1 - x0, y1 - y0), MAX_GROUP_REACH_PX)
    h, w = image.shape
    xa, ya = max(x0 + guess[0] - reach, 0), max(y0 + guess[1] - reach, 0)
    xb, yb = min(x1 + guess[0] + reach, w), min(y1 + guess[1] + reach, h)
    tpl = np.asarray(reference[y0:y1, x0:x1], np.float32)
    if xb - xa <= tpl.shape[1] or yb - ya <= tpl.shape[0]:
        return None
    win = np.asarray(image[ya:yb, xa:xb], np.float32)
    corr = np.nan_to_num(cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED), nan=-1.0)
    _, best, _, (ix, iy) = cv2.minMaxLoc(corr)
    edge = ix in (0, corr.shape[1] - 1) or iy in (0, corr.shape[0] - 1)
    if edge or best < min_zncc or second_peak(corr, (ix, iy), None) >= ambiguity * best:
        return None
    return xa + ix - x0, ya + iy - y0


@dataclass
class LookAlike:
    """Where a subset's look-alikes lie in its first reference frame, measured the first
    time it is asked (:func:`~twin.tracking.zncc_search.subset_rivals`: one wide
    correlation, so a subset that never jumps costs nothing)."""

    image: np.ndarray
    patch: tuple[np.ndarray, tuple[int, int]]
    subset: ReferenceSubset
    radius: int
    options: DicOptions

    @cached_property
    def offsets_px(self) -> np.ndarray:
        return subset_rivals(self.image, self.patch, self.subset, self.radius, self.options)

    @cached_property
    def distance_px(self) -> float:
        """The nearest look-alike's distance (``inf``: none)."""
        return nearest_px(self.offsets_px)

    @cached_property
    def _half_square_px2(self) -> np.ndarray:
        """|p|² / 2 of every look-alike offset p (the test in :meth:`makes_ambiguous`)."""
        return 0.5 * (self.offsets_px**2).sum(axis=1)

    def makes_ambiguous(
        self,
        jump_px: tuple[float, float],
        window: tuple[tuple[int, int], tuple[int, int]] | None,
        lost_at: tuple[tuple[float, float], int, tuple[int, int]] | None = None,
    ) -> bool:
        """Whether a jump ``jump_px`` = (du, dv) from the last accepted sample could as well
        be a look-alike's: longer than the search range (found by the coarse-to-fine
        search), or — for a look-alike at offset p nearer to the jump than no motion is
        (p · jump ≥ |p|² / 2: the other explanation, the subset moved by jump − p, is the
        smaller motion) — where that other place was not searched: outside the integer
        search's ``window`` ((rows, columns) of its correlation surface, and the peak's
        (column, row) in it; None: not searched at full resolution). Inside it, the
        correlation there was measured, and a rival peak nearly as high as the match flags
        ``ambiguous`` by itself (:func:`second_peak`). So a parapet whose panels repeat
        along x is not made ambiguous by a vertical jump, nor by a horizontal one its
        correlation tells from the panel beside.

        ``lost_at`` = (the match's centre, the subset's half-size, the picture's shape) is
        given for a subset lost since its last accepted sample because its motion outran
        the search (``search_edge``): then also a look-alike whose other explanation lies
        within the tracker's reach (:func:`one_frame_reach_px`), whatever its length,
        makes the jump ambiguous where it puts the subset partly outside the picture —
        there neither search nor registration can tell it from the match. (On the Tacoma
        film's frame
        moved by a known motion, a railing point leaving the picture was lost for five
        frames and then matched 8.9 px from the truth, on the panel beside it, as the
        smaller motion.)

        A look-alike lies at least 2 px away (outside the 8-connected region of its own
        peak), so a jump of 1 px or less never asks."""
        jump = np.asarray(jump_px, float)
        if float(np.hypot(*jump)) <= 1.0 or not np.isfinite(self.distance_px):
            return False
        if lost_at is not None and self._outside_picture(jump, *lost_at):
            return True
        if float(np.hypot(*jump)) > self.radius:
            return True
        p = self.offsets_px[self.offsets_px @ jump >= self._half_square_px2]
        if not len(p) or window is None:
            return bool(len(p))
        (rows, cols), (ix, iy) = window
        ax, ay = np.rint(ix - p[:, 0]), np.rint(iy - p[:, 1])
        return bool(((ax < 0) | (ax >= cols) | (ay < 0) | (ay >= rows)).any())

    def _outside_picture(
        self, jump: np.ndarray, match_px: tuple[float, float], half: int, shape: tuple[int, int]
    ) -> bool:
        """Whether a look-alike whose other explanation of ``jump`` lies within the
        tracker's reach puts the subset (``half`` px either side of ``match_px`` − p) partly
        outside a picture of ``shape`` (:meth:`makes_ambiguous`)."""
        reach = one_frame_reach_px(self.radius, self.options.pyramid_levels)
        p = self.offsets_px[np.hypot(*(jump - self.offsets_px).T) <= reach]
        x, y = match_px[0] - p[:, 0], match_px[1] - p[:, 1]
        h, w = shape
        return bool(((x < half) | (x > w - 1 - half) | (y < half) | (y > h - 1 - half)).any())
