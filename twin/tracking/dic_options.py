"""The settings of subset DIC (``twin track --method dic``): subset and search sizes, the
reference strategy, the acceptance thresholds and the large-motion aids
(:mod:`twin.tracking.dic`)."""

from __future__ import annotations

from dataclasses import dataclass

from twin.errors import TwinError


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
    #: σ of the Gaussian both images are smoothed by before IC-GN (Pan 2013; 0: none):
    #: removes the interpolation bias of sharp, under-sampled edges (see icgn)
    prefilter_sigma_px: float = 1.0
    #: a grid of subsets this far apart (px) in every ROI instead of one at its centre
    step_px: int | None = None
    #: where the search's peak hits its window's edge, search images halved this many
    #: times (reaching ±search_px · 2^levels) before flagging search_edge
    pyramid_levels: int = 2
    #: where a frame's motion outran some subsets' searches, find their ROI as one template
    #: (FFT correlation up to its own size) and measure them again from there
    group_start: bool = True
    #: register every accepted match back into its reference: a round trip that misses
    #: its start (twin.tracking.round_trip) flags the sample inconsistent (off by default:
    #: on the Tacoma film it flags up to 79 % of a deck point's samples, whose round trips
    #: miss by 1–3.5 px at ZNCC 0.88–0.96 — matches no better than that along their weak
    #: direction; and it costs a second registration per sample)
    forward_backward: bool = False
    #: a member of a declared rigid group (the ROIs' ``group``) more than this (px) from
    #: its group's median displacement in a frame is flagged ambiguous
    rigid_tolerance_px: float = 2.0
    #: the subset's shape function: "affine" (first order) or "quadratic" (second order,
    #: twin.tracking.icgn_quadratic: a displacement that curves within one subset)
    shape: str = "affine"
    #: a grid's subsets measured reliability-guided (Pan 2009): the best-correlated
    #: accepted subset's answer starts its neighbours' searches (False: each from its own
    #: last displacement)
    guided: bool = True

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
        if not 0 <= self.pyramid_levels <= 4:
            raise TwinError(f"pyramid_levels: must be 0 … 4 (got {self.pyramid_levels})")
        if self.step_px is not None and self.step_px < 1:
            raise TwinError(f"--step: must be >= 1 px (got {self.step_px})")
        if not 0 <= self.prefilter_sigma_px <= 5:
            raise TwinError(
                f"--prefilter-px: must be in [0, 5] px (got {self.prefilter_sigma_px:g})"
            )
        if self.shape not in ("affine", "quadratic"):
            raise TwinError(f"--shape: {self.shape!r} is not 'affine' or 'quadratic'")
        if not self.rigid_tolerance_px > 0:
            raise TwinError(f"rigid_tolerance_px: must be > 0 (got {self.rigid_tolerance_px:g})")
