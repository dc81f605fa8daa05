"""Where a picture can be tracked by subset DIC: the points of a grid whose patch holds a
two-dimensional texture (``experiments/tacoma_points.py``, the known-motion check of
:mod:`twin.tracking.known_motion`)."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from twin.errors import TwinError
from twin.tracking.borders import picture_box


def patch_conditioning(grad_x: np.ndarray, grad_y: np.ndarray, x: int, y: int, half: int) -> float:
    """Smaller over larger eigenvalue of the gradient structure tensor of the
    (2·half + 1)² patch at (x, y): 1 for texture in every direction, 0 for an edge or a
    blank."""
    a = grad_x[y - half : y + half + 1, x - half : x + half + 1]
    b = grad_y[y - half : y + half + 1, x - half : x + half + 1]
    m = np.array([[(a * a).sum(), (a * b).sum()], [(a * b).sum(), (b * b).sum()]])
    w = np.linalg.eigvalsh(m)
    return float(w[0] / w[1]) if w[1] > 0 else 0.0


def textured_points(
    image: np.ndarray,
    *,
    half_px: int = 10,
    step_px: int = 10,
    origin_px: tuple[int, int] = (15, 95),
    min_spread_dn: float = 6.0,
    min_conditioning: float = 0.2,
) -> list[tuple[int, int, float]]:
    """The grid points (every ``step_px`` from ``origin_px`` = (x, y), rightwards and
    downwards) whose (2·half_px + 1)² patch spreads more than ``min_spread_dn`` (standard
    deviation) and whose gradient structure tensor (Gaussian σ = 1 px, as the DIC
    pre-filter) has a smaller-over-larger eigenvalue ratio of at least
    ``min_conditioning`` — a two-dimensional texture, not an edge or a brightness ramp —
    and which lie, with the two pixels DIC's gradient needs, inside the picture's black
    borders (:func:`twin.tracking.borders.picture_box`: a film's black rows are no texture
    of the scene, nor its static edge).

    Returns
    -------
    list of (x, y, conditioning)
    """
    img = np.asarray(image, float)
    if img.ndim != 2:
        raise TwinError(f"textured_points: a grey (H, W) picture is needed (got shape {img.shape})")
    gy, gx = np.gradient(gaussian_filter(img, 1.0))
    r0, r1, c0, c1 = picture_box(img)
    m = half_px + 2
    points = []
    for y in range(origin_px[1], r1 - m, step_px):
        for x in range(origin_px[0], c1 - m, step_px):
            if y < r0 + m or x < c0 + m:
                continue  # the grid keeps its origin; its points in the border are left out
            patch = img[y - half_px : y + half_px + 1, x - half_px : x + half_px + 1]
            if patch.std() <= min_spread_dn:
                continue
            c = patch_conditioning(gx, gy, x, y, half_px)
            if c >= min_conditioning:
                points.append((x, y, c))
    return points
