"""Forward–backward consistency of a DIC match: the match registered back into its
reference must return to where it started.

A subset of the reference found in the current frame at displacement d is checked by
taking the current frame's subset at the match (on its nearest whole pixel) and
registering it back into the reference from −d. A true match returns to the start; a
false one — a local optimum of a changed or occluded subset, a partial look-alike — lands
elsewhere or does not converge, and the sample is flagged instead of believed.
"""

from __future__ import annotations

import numpy as np

from twin.tracking.icgn import ReferenceSubset, Registration, reference_subset, register

#: How far (px, per axis) the round trip may miss its start: IC-GN's noise stays far
#: below it, a strongly strained real subset (the Tacoma film's deck: 0.3 strain) misses
#: by up to ~0.9 px, a false match by pixels to whole target spacings.
ROUND_TRIP_PX = 1.0


def returns_to_start(
    reference: np.ndarray,
    image: np.ndarray,
    sub: ReferenceSubset,
    reg: Registration,
    observable: str | None = None,
) -> bool:
    """Whether ``reg`` (``sub`` of ``reference`` found in ``image``) survives the round
    trip: the point the backward registration lands on is the one the forward warp sends to
    the back subset's centre, to :data:`ROUND_TRIP_PX` (along the ``observable`` axis only,
    for an edge). True where the back subset cannot be taken (at the frame's border)."""
    cx, cy = sub.centre
    x, y = round(cx + reg.u), round(cy + reg.v)
    back = reference_subset(image, x, y, sub.half, sub.prefilter_sigma_px)
    if back is None:
        return True
    # the forward warp x ↦ c + d + (I + G)(x − c); its inverse starts the way back
    ux, uy, vx, vy = reg.gradients
    a = np.array([[1 + ux, uy], [vx, 1 + vy]])
    try:
        inv = np.linalg.inv(a)
    except np.linalg.LinAlgError:
        return False
    start = (inv[0, 0] - 1, inv[0, 1], inv[1, 0], inv[1, 1] - 1)
    rb = register(reference, back, (-reg.u, -reg.v), only=observable, start_gradients=start)
    if not (rb.inside and np.isfinite(rb.u) and np.isfinite(rb.v)):
        return False
    # the reference point the forward warp sends to (x, y): c + (I + G)⁻¹ δ, δ = (x, y) −
    # (c + d) the back subset's offset from the match
    px, py = np.array([cx, cy]) + inv @ np.array([x - (cx + reg.u), y - (cy + reg.v)])
    miss_x, miss_y = x + rb.u - px, y + rb.v - py
    if observable == "x":
        return abs(miss_x) <= ROUND_TRIP_PX
    if observable == "y":
        return abs(miss_y) <= ROUND_TRIP_PX
    return abs(miss_x) <= ROUND_TRIP_PX and abs(miss_y) <= ROUND_TRIP_PX
