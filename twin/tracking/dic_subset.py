"""One DIC subset tracked through the frames (:mod:`twin.tracking.dic` describes the
steps): its state (reference, offsets, last displacement, look-alikes), one frame's
measurement against the current reference — integer search, IC-GN, every flag — and what
that measurement changes (the next search's start, an incremental reference's renewal).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from twin.tracking.centroid import (
    AMBIGUOUS,
    ILL_CONDITIONED,
    INCONSISTENT,
    LOST,
    LOW_CORRELATION,
    SATURATED,
    SEARCH_EDGE,
)
from twin.tracking.dic_options import DicOptions
from twin.tracking.facets import Facet
from twin.tracking.icgn import ReferenceSubset, reference_subset, register
from twin.tracking.icgn_quadratic import register_quadratic
from twin.tracking.round_trip import returns_to_start
from twin.tracking.zncc_search import (
    LookAlike,
    pyramid_search,
    rival_peak,
    search,
    search_template,
)

#: A subset with more than this fraction of its pixels at the saturation level is flagged
#: (a few clipped pixels among hundreds barely move the match; a clipped patch does).
SATURATED_FRACTION = 0.02
#: A converged match this good is followed (the next search starts there) though it is
#: flagged low_correlation, so a subset whose look changes for a few frames is found again.
FOLLOW_ZNCC = 0.5
#: The sub-pixel solution may lie this fraction of the subset's side (at least 3 px) from
#: its integer ZNCC peak before the sample is flagged low_correlation. On the Tacoma film
#: (21 px subsets) rotated and stretched subsets end up to 3.6 px from the peak of the
#: undeformed template with a ZNCC of 0.8–1.0; subsets that latched onto a neighbouring
#: cable or lamp post ended 9–12 px away.
MAX_REFINE_FRACTION = 0.25
#: Displacement gradients (|u_x|, |u_y|, |v_x|, |v_y|) above which an incremental reference
#: is renewed (0.1 is ~6° of rotation or 10 % of strain between the reference and the frame).
REBASE_GRADIENT = 0.1
#: An incremental reference's answer further than this (px) from where the first
#: reference matches with ZNCC ≥ ``update_below`` is flagged inconsistent (:func:`sample`).
#: (Against matches ≥ ``min_zncc`` it left 61 % of the Tacoma grid's samples valid, not
#: 75 %: flagged against first-reference matches of 0.80–0.95, no better founded.)
CONTRADICTION_PX = 2.0
#: Every this many frames, where the track has left the place the first reference last
#: confirmed, the first reference is looked for there too (:func:`_from_first`): a check
#: whose finding withdraws every sample since, whichever frame it comes in — on the
#: Tacoma grid 1.4 % of such looks find it, so looking every frame cost 40 % of the time.
SECOND_LOOK_EVERY = 3
#: cos 20°: an edge this close to an image axis leaves the other axis observable.
_AXIS_ALIGNED = float(np.cos(np.radians(20.0)))


@dataclass
class SubsetState:
    """One subset's tracking state: reference, accumulated offset, last displacement."""

    facet: Facet
    subset: ReferenceSubset | None
    patch: tuple[np.ndarray, tuple[int, int]] | None  # raw patch, centre in it
    offset: tuple[float, float] = (0.0, 0.0)  # reference centre − first reference centre
    last: tuple[float, float] = (0.0, 0.0)  # last displacement found from the reference
    gradients: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # its affine part
    #: Where the tracked point (the first reference's centre) lies from the current
    #: reference's centre, in that reference (sub-pixel: references sit on whole pixels)
    anchor: tuple[float, float] = (0.0, 0.0)
    #: The last frame matched (not the reference) and the tracked point in it: where an
    #: incremental reference that stops matching is renewed from
    good: tuple[np.ndarray, float, float] | None = None
    #: The subset's look-alikes in its first reference frame, and the last accepted
    #: displacement: where a look-alike exists, a jump beyond the search range (or half
    #: its distance) is ambiguous, never silent
    look_alike: LookAlike | None = None
    valid: tuple[float, float] = (0.0, 0.0)
    #: Whether the subset was lost since that sample with its motion outrunning the
    #: search (``search_edge``: :meth:`LookAlike.makes_ambiguous` is told where the match is)
    outran: bool = False
    #: The current reference frame (for the round trip, :mod:`twin.tracking.round_trip`)
    image: np.ndarray | None = None
    #: The first reference (subset, patch, frame), kept once an incremental reference
    #: replaced it: tried first in every frame, and taken back wherever it matches
    first: tuple | None = None
    #: The frame being measured (set by the caller), the last frame whose accepted answer
    #: the first reference confirmed (measured with it, or its ZNCC ≥ ``update_below``
    #: match within :data:`CONTRADICTION_PX`), and — after a contradiction — the first
    #: frame whose accepted samples the caller withdraws (:func:`sample`)
    frame: int = 0
    confirmed: int = -1
    confirmed_at: tuple[float, float] = (0.0, 0.0)
    withdraw_from: int | None = None
    #: Since then, where the first reference's trial put the point in each frame it
    #: converged in, and its ZNCC: frame → (u, v, zncc) (a sample it agrees with is kept)
    trials: dict = field(default_factory=dict)


def subset_reference(image: np.ndarray, facet: Facet, x: int, y: int, sigma_px: float) -> tuple:
    """The IC-GN subset at (x, y) and, for the integer search, the raw patch around it
    (with half a subset of margin where the frame has it, so the template can be
    deformed) and the centre's place in that patch."""
    half = facet.size // 2
    sub = reference_subset(image, x, y, half, sigma_px)
    patch = None
    if sub is not None:
        h, w = image.shape
        m = half // 2 + 2
        xa, ya = max(x - half - m, 0), max(y - half - m, 0)
        xb, yb = min(x + half + m + 1, w), min(y + half + m + 1, h)
        patch = (np.asarray(image[ya:yb, xa:xb], np.float32), (x - xa, y - ya))
    return sub, patch


#: Flags after which an incremental reference is renewed from the last matched frame and
#: the frame tried again (the subset's look changed faster than the ZNCC rule renews it).
RETRY_FLAGS = LOW_CORRELATION | AMBIGUOUS | SEARCH_EDGE


@dataclass(frozen=True)
class _Outcome:
    """One subset's answer in one frame (:func:`measure`) and what it asks of the
    subset's state (:func:`advance`): where the next search starts (``follow``), the
    warp's affine part and the tracked point of an accepted sample, and whether the
    incremental reference is renewed at that point (``rebase``: its displacement (pu, pv)
    from its place in the current reference)."""

    u: float
    v: float
    flags: int
    zncc: float
    follow: tuple[float, float] | None = None
    gradients: tuple[float, float, float, float] | None = None
    point: tuple[float, float] | None = None
    rebase: tuple[float, float] | None = None
    #: Where the match put the tracked point (from the first reference) though a flag
    #: rejects it: what another reference's answer is compared with (:func:`sample`)
    seen: tuple[float, float] | None = None

    @property
    def sample(self) -> tuple[float, float, int, float]:
        return self.u, self.v, self.flags, self.zncc


_NOTHING = _Outcome(np.nan, np.nan, LOST, 0.0)


def sample(
    st: SubsetState, image: np.ndarray, opt: DicOptions, full_scale: int
) -> tuple[float, float, int, float]:
    """(dx, dy) from the first reference, flags and ZNCC of one subset in one frame; with
    an incremental reference, the first reference is tried first (:func:`_from_first`), and
    a frame that does not match is tried once more against the last frame that did (which
    then becomes the reference). :func:`measure` reads the subset's state; this changes it
    (through :func:`_from_first`, :func:`confirm`, :func:`advance` and :func:`_rebase_at`)."""
    incremental = opt.reference == "incremental"
    out, against = (
        _from_first(st, image, opt, full_scale) if incremental and st.first else (None, None)
    )
    if out is None:
        out = measure(st, image, opt, full_scale)
        if incremental and out.flags & RETRY_FLAGS and st.good is not None:
            if _rebase_at(st, *st.good, opt.min_conditioning):
                out = measure(st, image, opt, full_scale)
        if against is not None and not out.flags:
            if np.hypot(out.u - against[0], out.v - against[1]) > CONTRADICTION_PX:
                # the first reference matches well elsewhere: neither answer is believed,
                # nor what the current reference answered since the first last agreed
                out = replace(out, u=np.nan, v=np.nan, flags=INCONSISTENT, point=None,
                              rebase=None, seen=(out.u, out.v))  # fmt: skip
                st.withdraw_from = st.confirmed + 1
            else:
                confirm(st, out)  # the first reference's good match agrees
    advance(st, out, image, opt.min_conditioning)
    return out.sample


def confirm(st: SubsetState, out: _Outcome) -> None:
    """Note that this frame's accepted answer was measured with the first reference (or
    agrees with its good match): the place later contradictions withdraw samples back to,
    and where the first reference is looked for when the track leaves it."""
    st.confirmed, st.confirmed_at = st.frame, (out.u, out.v)
    if st.withdraw_from is None:  # else the withdrawal still needs them (:func:`withdrawn`)
        st.trials.clear()


def withdrawn(
    st: SubsetState, accepted: Callable[[int], tuple[float, float] | None], min_zncc: float
) -> list[int]:
    """The frames whose accepted samples a contradiction withdraws, the mark cleared:
    where an incremental reference's answer contradicts the first reference's good match
    (:func:`sample`), each sample since the first last confirmed the track (it may have
    followed something that passed in front) unless the first reference's own trial that
    frame put the point within :data:`CONTRADICTION_PX` of it with a ZNCC ≥ ``min_zncc``.
    ``accepted(k)``: the subset's sample (dx, dy) in frame k, None where it was flagged."""
    if st.withdraw_from is None:
        return []
    frames = []
    for k in range(st.withdraw_from, st.frame):
        uv = accepted(k)
        if uv is None:
            continue
        u, v, z = st.trials.get(k, (np.nan, np.nan, 0.0))
        if not (z >= min_zncc and np.hypot(uv[0] - u, uv[1] - v) <= CONTRADICTION_PX):
            frames.append(k)
    st.withdraw_from = None
    if st.confirmed == st.frame:  # the first reference taken back: a fresh start
        st.trials.clear()
    return frames


def _from_first(
    st: SubsetState, image: np.ndarray, opt: DicOptions, full_scale: int
) -> tuple[_Outcome | None, tuple[float, float] | None]:
    """The frame measured against the first reference, from the last accepted
    displacement, and — where that is accepted with a ZNCC of at least ``update_below`` —
    the first reference taken back (the outcome; None: the current one is kept). An
    incremental reference carries the registration error of every renewal, and one
    renewed while something passed in front of the subset follows the occluder (on the
    Tacoma film the tower-base point (175, 95), covered by the far deck's roll, came back
    8 px off where its first reference matched again at ZNCC 0.98–1.00); the first
    reference has neither.

    Where the first reference matches that well but is flagged ``ambiguous`` only (a jump
    rule or a rival peak holds it back), the second item is where it put the point: an
    answer of the current reference more than :data:`CONTRADICTION_PX` from it is flagged
    ``inconsistent`` by :func:`sample` — two references of one point disagree, and neither
    is believed (on the Tacoma film a railing-end point went 14 px along the railing in
    steps each under half its look-alike spacing, while its first reference still matched
    frame 0 at ZNCC 0.96 where it had started).

    Where that search finds no such match and the track has moved more than half the
    search range from where the first reference last confirmed it, the first reference is
    also looked for there (every :data:`SECOND_LOOK_EVERY` frames): an occluder with a
    texture of its own can carry an incremental reference away. Taken back there, it asks
    the caller to withdraw the samples since that confirmation (``st.withdraw_from``)."""
    out = _first_trial(st, image, opt, full_scale, st.valid)
    away = np.hypot(*np.subtract(st.valid, st.confirmed_at)) > opt.search_px / 2
    if not _stands(out, opt) and away and st.frame % SECOND_LOOK_EVERY == 0:
        # the track has left the place the first reference last confirmed: look there too
        # (a textured occluder can carry an incremental reference away with it)
        out = _first_trial(st, image, opt, full_scale, st.confirmed_at)
        if _stands(out, opt) and not out.flags:  # taken back where the track had left
            st.withdraw_from = st.confirmed + 1  # what the track did since is in question
    if not _stands(out, opt):
        return None, None  # no match good enough to stand against the current reference's
    if out.flags:  # a good match the jump rules reject: what the current one must agree with
        return None, out.seen
    (st.subset, st.patch, st.image), st.first = st.first, None
    st.offset = st.anchor = (0.0, 0.0)
    st.last, st.gradients, st.good = st.valid, (0.0, 0.0, 0.0, 0.0), None
    return out, None


def _stands(out: _Outcome, opt: DicOptions) -> bool:
    """Whether a first-reference trial matched well enough (ZNCC ≥ ``update_below``,
    flagged at most ``ambiguous``) to stand against the current reference's answer."""
    return not out.flags & ~AMBIGUOUS and out.zncc >= opt.update_below


def _first_trial(
    st: SubsetState, image: np.ndarray, opt: DicOptions, full_scale: int, start: tuple
) -> _Outcome:
    """The frame measured against the first reference, its search centred on ``start``
    (a displacement from it), the jump rules judged from the last accepted sample; where
    it put the point is kept in ``st.trials``."""
    sub, patch, img0 = st.first
    zero = (0.0, 0.0)
    trial = replace(
        st, subset=sub, patch=patch, image=img0, offset=zero, anchor=zero, last=start,
        gradients=(0.0, 0.0, 0.0, 0.0), good=None, first=None,
    )  # fmt: skip
    out = measure(trial, image, opt, full_scale)
    seen = (out.u, out.v) if not out.flags else out.seen
    if seen is not None and np.isfinite(seen).all():
        known = st.trials.get(st.frame)
        if known is None or out.zncc > known[2]:
            st.trials[st.frame] = (*seen, out.zncc)
    return out


def advance(st: SubsetState, out: _Outcome, image: np.ndarray, min_conditioning: float) -> None:
    """Apply what a frame's outcome asks of the subset's state; an accepted sample
    measured with the first reference confirms the track (:func:`confirm`)."""
    if out.follow is not None:
        st.last = out.follow
    if out.gradients is not None:
        st.gradients = out.gradients
    if out.point is not None:
        st.good = (image, *out.point)
        st.valid, st.outran = (out.u, out.v), False
        if st.first is None:
            confirm(st, out)
    elif out.flags & SEARCH_EDGE:
        st.outran = True
    if out.rebase is not None:
        _rebase(st, image, *out.rebase, min_conditioning)


def measure(st: SubsetState, image: np.ndarray, opt: DicOptions, full_scale: int) -> _Outcome:
    """One subset in one frame against its current reference, the state read, not
    changed: integer search (coarse-to-fine at the window's edge), IC-GN, the flags."""
    sub = st.subset
    if sub is None or st.patch is None:
        return _NOTHING
    cx, cy = sub.centre
    gx, gy = round(st.last[0]), round(st.last[1])
    observable = _observable_axis(sub, opt.min_conditioning)
    found = _integer_peak(st, image, opt, (cx + gx, cy + gy), observable)
    if found is None:
        return _NOTHING
    ix, iy, flags, window, rival_at = found
    # along an edge the search's integer offset is arbitrary: stay where the subset was
    guess = (gx if observable == "y" else gx + ix, gy if observable == "x" else gy + iy)
    if abs(guess[0] - st.last[0]) <= 1 and abs(guess[1] - st.last[1]) <= 1:
        guess = st.last  # the last sub-pixel solution is the closer start (fewer steps)
    reg = _register_robustly(image, sub, guess, observable, st.gradients, opt.shape)
    if not reg.inside:
        return _NOTHING
    if not (np.isfinite(reg.u) and np.isfinite(reg.v)):
        return _Outcome(np.nan, np.nan, flags | LOW_CORRELATION, 0.0)
    if rival_at is not None and not _rival_holds(image, sub, st, opt, reg, (gx, gy), rival_at):
        flags &= ~AMBIGUOUS  # the rival, registered too, is clearly the worse match
    if reg.zncc < opt.min_zncc or _left_peak(reg, (gx + ix, gy + iy), observable, sub.size):
        flags |= LOW_CORRELATION
    if _saturated(image, sub.half, cx + reg.u, cy + reg.v, opt, full_scale):
        flags |= SATURATED
    pu, pv = _tracked_point(reg, st.anchor)  # from the point's place in this reference
    u = st.offset[0] + st.anchor[0] + pu
    v = st.offset[1] + st.anchor[1] + pv
    jump = (u - st.valid[0], v - st.valid[1])
    look = st.look_alike
    lost_at = ((cx + reg.u, cy + reg.v), sub.half, image.shape) if st.outran else None
    if look is not None and look.makes_ambiguous(jump, window, lost_at):
        flags |= AMBIGUOUS  # a look-alike could as well have made this jump
    if sub.conditioning < opt.min_conditioning:
        return _edge_outcome(sub, u, v, flags | ILL_CONDITIONED, reg.zncc)
    if flags:
        follow = flags == LOW_CORRELATION and reg.converged and reg.zncc >= FOLLOW_ZNCC
        # not believed, but the best guess of where to look next
        nxt = (reg.u, reg.v) if follow else None
        return _Outcome(np.nan, np.nan, flags, reg.zncc, follow=nxt, seen=(u, v))
    if opt.forward_backward and not returns_to_start(st.image, image, sub, reg, observable):
        return _Outcome(np.nan, np.nan, INCONSISTENT, reg.zncc, follow=(reg.u, reg.v))
    strained = max(abs(g) for g in reg.gradients) > REBASE_GRADIENT
    renew = opt.reference == "incremental" and (reg.zncc < opt.update_below or strained)
    return _Outcome(
        u,
        v,
        0,
        reg.zncc,
        follow=(reg.u, reg.v),
        gradients=reg.gradients,
        point=(cx + st.anchor[0] + pu, cy + st.anchor[1] + pv),
        rebase=(pu, pv) if renew else None,
    )


def _integer_peak(
    st: SubsetState,
    image: np.ndarray,
    opt: DicOptions,
    at: tuple[int, int],
    observable: str | None,
) -> tuple[int, int, int, tuple | None, tuple[int, int] | None] | None:
    """The integer ZNCC peak (offset from ``at``) of the subset's deformed template, the
    search's flags (search_edge, ambiguous), its window (the correlation surface's shape
    and the peak's place in it; None where the peak was found coarse-to-fine, as where
    the window's edge holds it, or along one axis only) and the offset from ``at`` of the
    rival peak that made the search ambiguous (None: none in the window did); None where
    the window leaves the frame."""
    sub = st.subset
    tpl = search_template(*st.patch, sub.half, st.gradients)
    radius = st.facet.search_px or opt.search_px
    found = search(image, tpl, *at, radius)
    if found is None:
        return None
    coarse_second, coarse = 0.0, False
    if found[3] and opt.pyramid_levels and sub.conditioning >= opt.min_conditioning:
        far = pyramid_search(image, tpl, *at, radius, opt.pyramid_levels)
        if far is not None:
            (found, coarse_second), coarse = far, True
    ix, iy, best, at_edge, corr, peak = found
    flags, rival = _search_flags(sub, opt, observable, best, at_edge, corr, peak)
    if coarse_second >= opt.ambiguity:
        flags |= AMBIGUOUS
        rival = None
    window = None if coarse or observable is not None else (corr.shape, peak)
    # the rival's offset from ``at``, as (ix, iy) is the peak's
    rival_at = None if rival is None else (ix + rival[0] - peak[0], iy + rival[1] - peak[1])
    return ix, iy, flags, window, rival_at


def _saturated(
    image: np.ndarray, half: int, x: float, y: float, opt: DicOptions, full_scale: int
) -> bool:
    """Whether more than :data:`SATURATED_FRACTION` of the matched subset's pixels sit at
    the saturation level."""
    x, y = round(x), round(y)
    patch = image[max(y - half, 0) : y + half + 1, max(x - half, 0) : x + half + 1]
    sat = full_scale if opt.saturation_dn is None else opt.saturation_dn
    return bool(patch.size and (patch >= sat).mean() > SATURATED_FRACTION)


def _edge_outcome(sub: ReferenceSubset, u: float, v: float, flags: int, zncc: float) -> _Outcome:
    """An ill-conditioned subset's sample: the axis along its edge NaN (both for an
    oblique edge), the other kept unless another flag rejects the sample. Its state is
    left as it was (an edge is never a reference to follow)."""
    ax, ay = abs(sub.weak_axis[0]), abs(sub.weak_axis[1])
    if ax >= _AXIS_ALIGNED:
        u = np.nan  # an edge along x: the motion along x is not observable
    elif ay >= _AXIS_ALIGNED:
        v = np.nan
    else:
        u = v = np.nan
    if flags & ~ILL_CONDITIONED:
        return _Outcome(np.nan, np.nan, flags, zncc)
    return _Outcome(u, v, flags, zncc)


def _tracked_point(reg, anchor: tuple[float, float]) -> tuple[float, float]:
    """Displacement of the tracked point from its place in the current reference (the
    reference's centre + ``anchor``): the warp's translation plus its linear part applied
    to the anchor — a subset that rotates moves its off-centre points differently from its
    centre."""
    ux, uy, vx, vy = reg.gradients
    ax, ay = anchor
    return (reg.u + (1 + ux) * ax + uy * ay - ax, reg.v + vx * ax + (1 + vy) * ay - ay)


def _observable_axis(sub: ReferenceSubset, min_conditioning: float) -> str | None:
    """The one axis ("x" or "y") an ill-conditioned subset (an edge within 20° of an image
    axis) can be tracked along; None for a well-conditioned subset or an oblique edge."""
    if sub.conditioning >= min_conditioning:
        return None
    ax, ay = abs(sub.weak_axis[0]), abs(sub.weak_axis[1])
    return "y" if ax >= _AXIS_ALIGNED else "x" if ay >= _AXIS_ALIGNED else None


def _search_flags(
    sub: ReferenceSubset,
    opt: DicOptions,
    observable: str | None,
    best: float,
    at_edge: bool,
    corr: np.ndarray,
    peak: tuple[int, int],
) -> tuple[int, tuple[int, int] | None]:
    """search_edge and ambiguous from the integer correlation surface (along the
    observable axis only for an edge), and the (column, row) of the rival peak that made
    it ambiguous (None: none did)."""
    if observable == "x":  # only the observable axis can sit on the window's edge
        at_edge = peak[0] in (0, corr.shape[1] - 1)
    elif observable == "y":
        at_edge = peak[1] in (0, corr.shape[0] - 1)
    flags = SEARCH_EDGE if at_edge else 0
    rival = None
    if sub.conditioning >= opt.min_conditioning or observable is not None:
        second, where = rival_peak(corr, peak, observable)
        if best > 0 and second >= opt.ambiguity * best:
            flags |= AMBIGUOUS
            rival = where
    return flags, rival


def _rival_holds(
    image: np.ndarray,
    sub: ReferenceSubset,
    st: SubsetState,
    opt: DicOptions,
    reg,
    start: tuple[int, int],
    rival_at: tuple[int, int],
) -> bool:
    """Whether the integer search's rival peak stays a rival once registered as the match
    was: IC-GN from it (the same warp start and shape function) converges elsewhere than
    the match (more than 1 px away) with a ZNCC at least ``ambiguity`` of the match's.
    The integer search correlates the undeformed (or last-deformed) template at whole
    pixels, so a rotating or stretching subset reads its true peak low and a look-alike
    nearly as high (on the Tacoma film's parapet 0.893 against 0.873, where IC-GN
    reaches 0.979 at the match); the registered ZNCCs tell them apart, or the sample stays
    ``ambiguous`` — as it does where the rival cannot be registered (IC-GN leaves the frame
    or does not converge)."""
    observable = _observable_axis(sub, opt.min_conditioning)
    guess = (start[0] + rival_at[0], start[1] + rival_at[1])
    other = _register_robustly(image, sub, guess, observable, st.gradients, opt.shape)
    if not (other.inside and other.converged and np.isfinite(other.u) and np.isfinite(other.v)):
        return True  # it cannot be registered there: it stays a rival
    if np.hypot(other.u - reg.u, other.v - reg.v) <= 1.0:
        return False  # the rival's basin leads to the match: one peak
    return other.zncc >= opt.ambiguity * reg.zncc


def _left_peak(reg, peak_uv: tuple[int, int], observable: str | None, size: int) -> bool:
    """Whether the sub-pixel solution lies further than :data:`MAX_REFINE_FRACTION` of the
    subset's side (at least 3 px) from the integer correlation peak it started from (along
    the observable axes): it slid to another feature, and the ZNCC it reached there says
    nothing about this one."""
    du = abs(reg.u - peak_uv[0]) if observable != "y" else 0.0
    dv = abs(reg.v - peak_uv[1]) if observable != "x" else 0.0
    return max(du, dv) > max(3.0, MAX_REFINE_FRACTION * size)


def _register_robustly(
    image: np.ndarray,
    sub: ReferenceSubset,
    guess: tuple[float, float],
    observable: str | None,
    gradients: tuple[float, float, float, float],
    shape: str = "affine",
):
    """IC-GN from the last frame's warp; where that does not converge, from an
    undeformed warp; where the warp still runs away (a subset that changed too much
    to be a deformed copy), the displacement alone. ``shape="quadratic"`` tries the
    second-order shape function (:mod:`twin.tracking.icgn_quadratic`) from both starts
    first, then these."""
    starts = [gradients] if observable is None and any(gradients) else []
    starts.append(None)
    tries = [(register, {"start_gradients": g}) for g in starts]
    if shape == "quadratic":
        tries = [(register_quadratic, kw) for _, kw in tries] + tries
    tries.append((register, {"shape": "translation"}))
    reg = None
    for fit, kw in tries:
        reg = fit(image, sub, guess, only=observable, **kw)
        if reg.converged:
            return reg
    return reg
    return reg


def _rebase(
    st: SubsetState, image: np.ndarray, u: float, v: float, min_conditioning: float
) -> None:
    """Take the current frame around the tracked point (displaced by (u, v) from its place
    in the current reference) as the new reference subset (:func:`_rebase_at`)."""
    cx, cy = st.subset.centre
    _rebase_at(st, image, cx + st.anchor[0] + u, cy + st.anchor[1] + v, min_conditioning)


def _rebase_at(
    st: SubsetState, image: np.ndarray, px: float, py: float, min_conditioning: float
) -> bool:
    """Make ``image`` around the tracked point, at (px, py) in it, the new reference:
    centred on the nearest whole pixel, the point's sub-pixel offset from it kept as the
    anchor — unless the new subset is worse conditioned than ``min_conditioning`` while
    the old one was not (a subset that drifted onto an edge or a blur would lose an axis
    for good). Whether it was taken."""
    cx, cy = st.subset.centre
    x, y = round(px), round(py)
    sub, patch = subset_reference(image, st.facet, x, y, st.subset.prefilter_sigma_px)
    keep = st.subset.conditioning >= min_conditioning
    if sub is None or (sub.conditioning < min_conditioning and keep):
        return False
    if st.first is None:  # the reference being replaced is the first
        st.first = (st.subset, st.patch, st.image)
    st.offset = (st.offset[0] + x - cx, st.offset[1] + y - cy)
    st.anchor = (px - x, py - y)
    st.last = (0.0, 0.0)  # the new reference's centre, in the frame it was taken from
    st.gradients = (0.0, 0.0, 0.0, 0.0)
    st.subset, st.patch, st.image = sub, patch, image
    st.good = None  # the frame just taken is the reference: nothing newer to fall back on
    return True
