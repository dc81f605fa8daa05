"""Ellipse-fit centres of round targets: the image's iso-contour at θ, found to sub-pixel
between neighbouring pixels, fitted by a conic.

A blurred round dot (printed, or an LED seen obliquely) images as an ellipse whose
iso-intensity contours share its centre. Where two neighbouring pixels lie on either side
of θ, the contour crosses between them at the linear interpolation of their values; the
crossings of a region are fitted by the direct least-squares ellipse (Fitzgibbon, Pilu &
Fisher 1999, in Halíř & Flusser's numerically stable form, 1998), whose centre is the
target's. Unlike the binarised centroid [Eqs. (3.7)–(3.10)] it uses the edge's grey
values, so it does not lock to the pixel grid.
"""

from __future__ import annotations

import numpy as np

#: Fewest contour crossings a fit needs (five determine a conic; more average its noise).
MIN_POINTS = 12


def contour_points(image: np.ndarray, threshold: float) -> np.ndarray:
    """(N, 2) (x, y) where the iso-contour at ``threshold`` crosses between horizontally
    or vertically neighbouring pixels (pixel centres at integers)."""
    img = np.asarray(image, np.float64)
    pts = []
    for axis in (1, 0):
        a = img[:, :-1] if axis == 1 else img[:-1, :]
        b = img[:, 1:] if axis == 1 else img[1:, :]
        cross = (a - threshold) * (b - threshold) < 0
        rows, cols = np.nonzero(cross)
        t = (threshold - a[rows, cols]) / (b[rows, cols] - a[rows, cols])
        if axis == 1:
            pts.append(np.stack([cols + t, rows.astype(float)], axis=1))
        else:
            pts.append(np.stack([cols.astype(float), rows + t], axis=1))
    return np.concatenate(pts)


def fit_ellipse_centre(points: np.ndarray) -> tuple[float, float]:
    """Centre (x, y) of the least-squares ellipse through ``points`` (Halíř & Flusser's
    direct fit); NaN where the points are too few or fit no ellipse."""
    p = np.asarray(points, np.float64)
    if len(p) < MIN_POINTS:
        return np.nan, np.nan
    mean = p.mean(axis=0)
    scale = float(np.sqrt(((p - mean) ** 2).sum(axis=1).mean())) or 1.0
    x, y = ((p - mean) / scale).T
    d1 = np.stack([x * x, x * y, y * y], axis=1)
    d2 = np.stack([x, y, np.ones_like(x)], axis=1)
    s1, s2, s3 = d1.T @ d1, d1.T @ d2, d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        return np.nan, np.nan
    m = s1 + s2 @ t
    m = np.array([m[2] / 2, -m[1], m[0] / 2])  # C1⁻¹ · M
    _, vecs = np.linalg.eig(m)
    vecs = np.real(vecs)
    cond = 4 * vecs[0] * vecs[2] - vecs[1] ** 2
    if not (cond > 0).any():
        return np.nan, np.nan
    a1 = vecs[:, int(np.argmax(cond))]
    a, b, c = a1
    dd, e, _ = t @ a1
    den = b * b - 4 * a * c
    if den == 0:
        return np.nan, np.nan
    cx, cy = (2 * c * dd - b * e) / den, (2 * a * e - b * dd) / den
    return float(mean[0] + scale * cx), float(mean[1] + scale * cy)


def ellipse_centres(rois: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Ellipse-fit centres (x, y) of bright targets in a stack of ROIs (..., H, W), ROI
    pixels; NaN where no ellipse fits (the caller's flags say why a sample is lost)."""
    st = np.asarray(rois)
    flat = st.reshape(-1, *st.shape[-2:])
    out = np.array([fit_ellipse_centre(contour_points(r, threshold)) for r in flat])
    shape = st.shape[:-2]
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)
