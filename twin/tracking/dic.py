"""Subset digital image correlation (printed targets, ch. 4, and natural features in real
footage): integer ZNCC search around the previous displacement, then IC-GN on a bicubic
B-spline interpolant (:mod:`twin.tracking.icgn`), with a flag for every reason a sample
cannot be believed.

Per subset and frame:

1. the guess is the previous frame's displacement (so a search window never limits the
   motion, only the motion *between* frames), refined by an integer ZNCC search of
   ±``search_px`` around it (OpenCV ``TM_CCOEFF_NORMED``); a peak on the window's edge is
   searched for coarse-to-fine (:func:`twin.tracking.zncc_search.pyramid_search`, up to
   ±search_px · 2^``pyramid_levels``, the coarse peak refined at full resolution; a second
   coarse peak ≥ ``ambiguity`` of it flags ``ambiguous``) and flagged ``search_edge`` where
   it is not found there (a plain window three times as wide picked up false matches
   12–29 px off on the Tacoma film as "valid" before);
2. a second correlation peak (outside the main peak's basin) nearly as high as the first
   (≥ ``ambiguity`` of it) flags ``ambiguous`` (periodic texture: stripes, railings) unless,
   registered by IC-GN as the match is, it converges to the match or to a clearly worse
   ZNCC; a jump from the last accepted sample that a look-alike of the subset's first
   reference (:class:`~twin.tracking.zncc_search.LookAlike`) explains as the smaller
   motion, where that place was not searched, flags it too, and so — once the subset was
   lost with ``search_edge`` — does one whose place lies partly outside the picture;
3. IC-GN from the integer peak gives the sub-pixel displacement (both images smoothed by
   a Gaussian of ``prefilter_sigma_px`` first); a ZNCC below ``min_zncc``, or a solution
   further from the integer peak than a quarter of the subset (at least 3 px), flags
   ``low_correlation``; a subset with more than 2 % of its pixels at the saturation level
   flags ``saturated``;
4. a subset whose gradient matrix is nearly singular (an edge: smaller over larger
   eigenvalue below ``min_conditioning``) flags ``ill_conditioned``; the axis along the
   edge is NaN (unobservable), the one across it is kept when the edge lies within 20° of
   an image axis.

The affine warp starts from the last frame's, and the integer search correlates the
reference template deformed by it (rotating subsets are kept).

``reference="first"`` correlates every frame with the first; ``"incremental"`` keeps the
reference subset until its ZNCC drops below ``update_below`` or its warp's gradients pass
:data:`REBASE_GRADIENT`, and then takes the current frame around the tracked point as the
new reference — centred on a whole pixel, the point's sub-pixel offset from it carried as
the anchor, so the same material point is followed (drift only from the registration
error at those updates); a frame that stops matching is tried once more against the last
frame that matched. Once renewed, each frame is first measured against the first
reference, which is taken back wherever it matches with a ZNCC ≥ ``update_below`` (no
drift, and no occluder followed); where it matches that well but a jump rule holds it
back, a current answer more than 2 px from it is flagged ``inconsistent``.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator
from contextlib import nullcontext
from dataclasses import replace

import numpy as np

from twin.errors import TwinError
from twin.tracking.borders import picture_box
from twin.tracking.centroid import AMBIGUOUS, ILL_CONDITIONED, INCONSISTENT
from twin.tracking.dic_options import DicOptions
from twin.tracking.dic_subset import (
    RETRY_FLAGS,
    SubsetState,
    advance,
    measure,
    sample,
    subset_reference,
    withdrawn,
)
from twin.tracking.facets import (
    Facet,
    grid_neighbours,
    median_outliers,
    rigid_outliers,
    roi_facets,
)
from twin.tracking.icgn import frame_splines
from twin.tracking.rois import Roi
from twin.tracking.tracks import Tracks
from twin.tracking.zncc_search import LookAlike, group_shift

#: Frame pixels per subset below which a frame's B-spline coefficients are computed whole,
#: once, rather than per registration window (:func:`twin.tracking.icgn.frame_splines`):
#: a subset costs ~4–9 windows of ~0.26 ms a frame, a whole frame ~3e-5 ms a pixel, so a
#: subset pays for ~30,000 px (measured on the Tacoma film and a 1080p frame).
WHOLE_FRAME_PX_PER_SUBSET = 20_000


def _group_restart(
    states: list[SubsetState],
    row: list[tuple],
    groups: list[int],
    ref: np.ndarray,
    img: np.ndarray,
    opt: DicOptions,
    full_scale: int,
) -> None:
    """Measure again, from their group's shift, the subsets that did not match in this
    frame (search edge, low correlation, ambiguous: motion that outran their search, or
    the false peak a coarse search found), ``row`` updated in place; a sample that is
    still flagged is left as it was."""
    lost = {groups[i] for i, r in enumerate(row) if r[2] & RETRY_FLAGS}
    for g in lost:
        members = [i for i, gi in enumerate(groups) if gi == g]
        box = (
            min(states[i].facet.x0 for i in members),
            min(states[i].facet.y0 for i in members),
            max(states[i].facet.x0 + states[i].facet.size for i in members),
            max(states[i].facet.y0 + states[i].facet.size for i in members),
        )
        valid = np.array([states[i].valid for i in members])
        guess = tuple(round(float(c)) for c in np.median(valid, axis=0))
        shift = group_shift(ref, img, box, guess, opt.min_zncc, opt.ambiguity)
        for i in members if shift is not None else ():
            st = states[i]
            if not row[i][2] & RETRY_FLAGS:
                continue
            kept = st.last
            # the group's shift, from this subset's current reference
            st.last = (
                shift[0] - st.offset[0] - st.anchor[0],
                shift[1] - st.offset[1] - st.anchor[1],
            )
            out = measure(st, img, opt, full_scale)
            if out.flags & ~ILL_CONDITIONED:
                st.last = kept
                continue
            advance(st, out, img, opt.min_conditioning)
            row[i] = out.sample


def _neighbour_guess(st: SubsetState, nb: SubsetState, nb_sample: tuple) -> tuple[float, float]:
    """Where ``st``'s search starts from an accepted neighbour: the neighbour's
    displacement carried to ``st``'s centre by its warp's gradients (first order, Pan
    2009), from ``st``'s current reference."""
    ux, uy, vx, vy = nb.gradients
    ddx = st.facet.centre[0] - nb.facet.centre[0]
    ddy = st.facet.centre[1] - nb.facet.centre[1]
    u = nb_sample[0] + ux * ddx + uy * ddy
    v = nb_sample[1] + vx * ddx + vy * ddy
    return u - st.offset[0] - st.anchor[0], v - st.offset[1] - st.anchor[1]


def _from_neighbour(st, nb, nb_sample, img, opt, full_scale) -> tuple:
    """One subset's sample with its search started from an accepted neighbour; where that
    is not accepted, from its own last displacement (:func:`sample`)."""
    kept = st.last
    st.last = _neighbour_guess(st, nb, nb_sample)
    out = measure(st, img, opt, full_scale)
    if not out.flags & ~ILL_CONDITIONED:
        advance(st, out, img, opt.min_conditioning)
        return out.sample
    st.last = kept
    return sample(st, img, opt, full_scale)


def _accepted(r: tuple) -> bool:
    return r[2] == 0 and bool(np.isfinite(r[0]) and np.isfinite(r[1]))


def _guided_row(states, img, opt, full_scale, neighbours, rank) -> list[tuple]:
    """One frame's samples of every subset, reliability-guided (Pan 2009): in each grid,
    the subset ranked first (``rank``: the last frame's ZNCC) is measured from its own
    last displacement, then — best correlation first — each neighbour of an accepted
    subset from that subset's answer, so the reliable part of a grid leads the rest
    through a large motion; a subset no accepted neighbour reaches is measured on its own
    (the next seed)."""
    row: list[tuple | None] = [None] * len(states)
    for start in sorted(range(len(states)), key=lambda i: -rank[i]):
        if row[start] is not None:
            continue
        row[start] = sample(states[start], img, opt, full_scale)
        heap: list[tuple[float, int, int]] = []
        if _accepted(row[start]):
            heap = [(-row[start][3], i, start) for i in neighbours[start]]
        heapq.heapify(heap)
        while heap:
            _, i, j = heapq.heappop(heap)
            if row[i] is not None:
                continue
            row[i] = _from_neighbour(states[i], states[j], row[j], img, opt, full_scale)
            if _accepted(row[i]):
                for k in neighbours[i]:
                    if row[k] is None:
                        heapq.heappush(heap, (-row[i][3], k, i))
    return row


def dic_displacements(
    reference: np.ndarray,
    frames: Iterable[np.ndarray],
    facets: list[Facet],
    *,
    options: DicOptions | None = None,
    search_px: int | None = None,
    min_correlation: float | None = None,
    groups: list[int] | None = None,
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
    groups : list of int, optional
        A group number per facet (the facets of one ROI): where a frame's motion outruns
        some subsets' searches, their group's region is found as one template
        (:func:`~twin.tracking.zncc_search.group_shift`) and those subsets measured again
        from there; with ``options.guided`` a grid's subsets are measured
        reliability-guided (each from its best accepted neighbour's answer).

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
    .. [2] B. Pan, "Reliability-guided digital image correlation for image deformation
       measurement", Appl. Opt. 48, 1535–1542, 2009.
    """
    opt = options or DicOptions()
    if search_px is not None:
        opt = replace(opt, search_px=int(search_px))
    if min_correlation is not None:
        opt = replace(opt, min_zncc=float(min_correlation))
    opt.check()
    ref = np.asarray(reference)
    full_scale = 255 if ref.dtype == np.uint8 else 65535
    states = _initial_states(ref, facets, opt)
    d_rows, s_rows, f_rows = [], [], []
    guided = groups is not None and opt.guided
    near = grid_neighbours(facets, groups, min_members=2) if guided else []
    rank = [st.subset.conditioning if st.subset is not None else -1.0 for st in states]
    for k, frame in enumerate(frames):
        img = np.asarray(frame)
        for st in states:
            st.frame = k
        whole = img.size <= WHOLE_FRAME_PX_PER_SUBSET * len(states)
        with frame_splines(img, opt.prefilter_sigma_px) if whole else nullcontext():
            row = _frame_row(states, ref, img, opt, full_scale, guided, near, rank, groups)
        if guided:
            rank = [r[3] if _accepted(r) else -1.0 for r in row]
        d_rows.append([(r[0], r[1]) for r in row])
        f_rows.append([r[2] for r in row])
        s_rows.append([r[3] for r in row])
        _withdraw(states, d_rows, f_rows, opt.min_zncc)
    return _assembled(d_rows, s_rows, f_rows, facets, groups)


def _withdraw(states: list[SubsetState], d_rows: list, f_rows: list, min_zncc: float) -> None:
    """Flag ``inconsistent`` the accepted samples a subset's references no longer agree on
    (:func:`~twin.tracking.dic_subset.withdrawn`)."""
    for i, st in enumerate(states):
        # the subset's accepted sample in frame k (None: flagged)
        for k in withdrawn(st, lambda k, i=i: d_rows[k][i] if not f_rows[k][i] else None, min_zncc):
            d_rows[k][i], f_rows[k][i] = (np.nan, np.nan), INCONSISTENT


def _frame_row(states, ref, img, opt, full_scale, guided, near, rank, groups) -> list[tuple]:
    """Every subset's sample in one frame (guided or each on its own), the subsets a
    motion outran measured again from their group's shift."""
    if guided:
        row = _guided_row(states, img, opt, full_scale, near, rank)
    else:
        row = [sample(st, img, opt, full_scale) for st in states]
    if groups is not None and opt.group_start:
        _group_restart(states, row, groups, ref, img, opt, full_scale)
    return row


def _assembled(d_rows, s_rows, f_rows, facets: list[Facet], groups: list[int] | None) -> tuple:
    """The per-frame rows as (T, F, 2), (T, F) and (T, F) arrays, a grid subset its
    neighbours contradict (the normalised median test) flagged inconsistent."""
    shape = (len(d_rows), len(facets))
    d, flags = np.array(d_rows, float).reshape(*shape, 2), np.array(f_rows, int).reshape(shape)
    if groups is not None:  # a grid subset its neighbours contradict: a false match
        odd = median_outliers(d, grid_neighbours(facets, groups))
        flags[odd] |= INCONSISTENT
        d[odd] = np.nan
    return d, np.array(s_rows, float).reshape(shape), flags


def _initial_states(ref: np.ndarray, facets: list[Facet], opt: DicOptions) -> list[SubsetState]:
    """Every facet's state on the reference frame, with its look-alikes there."""
    states = [
        SubsetState(f, *subset_reference(ref, f, *f.centre, opt.prefilter_sigma_px), image=ref)
        for f in facets
    ]
    for st in states:  # its look-alikes in this frame, measured when first needed
        if st.subset is not None and st.patch is not None:
            radius = st.facet.search_px or opt.search_px
            st.look_alike = LookAlike(ref, st.patch, st.subset, radius, opt)
    return states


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
        One region per target; its subset is centred on the ROI, or a grid of subsets
        fills it (``options.step_px`` or the ROI's ``step_px``; ids
        ``marker_id · 1000 + k``).
    options : DicOptions, optional
        Subset size, search range, reference strategy, thresholds.

    Returns
    -------
    Tracks
        Subset centres in frame pixels; flagged samples NaN (the observable axis of an
        ill-conditioned subset kept), the flag says why. Frames with black borders (a
        scanned film, a letterbox: :func:`twin.tracking.borders.picture_box` of the first
        frame) are measured inside them: a subset that reaches a border is ``lost``.
    """
    opt = options or DicOptions()
    opt.check()
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise TwinError("no frames to track")
    k0, ref = first
    facets = [f for r in rois for f in roi_facets(r, opt.subset_px, opt.step_px)]
    idx = [k0]
    # inside a film's or a letterbox's black borders: a subset holding their static edge
    # follows neither it nor the picture (twin.tracking.borders)
    r0, r1, c0, c1 = picture_box(ref)

    def rest() -> Iterator[np.ndarray]:
        yield ref[r0:r1, c0:c1]
        for k, f in frames:
            idx.append(k)
            yield f[r0:r1, c0:c1]

    groups = [g for g, r in enumerate(rois) for _ in roi_facets(r, opt.subset_px, opt.step_px)]
    inside = [replace(f, x0=f.x0 - c0, y0=f.y0 - r0) for f in facets]
    d, _, flags = dic_displacements(ref[r0:r1, c0:c1], rest(), inside, options=opt, groups=groups)
    rigid = [r.group for r in rois for _ in roi_facets(r, opt.subset_px, opt.step_px)]
    if any(g is not None for g in rigid):  # a member that left its declared rigid group
        odd = rigid_outliers(d, rigid, opt.rigid_tolerance_px)
        flags[odd] |= AMBIGUOUS
        d[odd] = np.nan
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
