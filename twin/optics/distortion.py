"""Lens distortion: the Brown–Conrady model (OpenCV's five coefficients).

A point on the ideal (pinhole) image at normalised coordinates (x, y) = ((u − c_u)/f,
(v − c_v)/f) is imaged at

    x_d = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
    y_d = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y,   r² = x² + y²

(Brown 1966, Conrady 1919; the coefficient order k1, k2, p1, p2, k3 of OpenCV's
``calibrateCamera``). :func:`undistort_normalised` inverts it by Newton's method on the
2 × 2 Jacobian, to 1e-12 in normalised units (far below a micro-pixel for any lens).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class BrownConrady:
    """Radial (k1, k2, k3) and tangential (p1, p2) distortion coefficients."""

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0

    @property
    def opencv(self) -> np.ndarray:
        """The coefficients in OpenCV's order (k1, k2, p1, p2, k3)."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    @property
    def is_identity(self) -> bool:
        """No distortion at all (every coefficient 0)."""
        return not any((self.k1, self.k2, self.p1, self.p2, self.k3))


def distort_normalised(xy: ArrayLike, d: BrownConrady) -> np.ndarray:
    """Ideal normalised image coordinates (..., 2) → distorted ones (Brown–Conrady)."""
    p = np.asarray(xy, float)
    x, y = p[..., 0], p[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))
    xd = x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x)
    yd = y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y
    return np.stack([xd, yd], axis=-1)


def _jacobian(x: np.ndarray, y: np.ndarray, d: BrownConrady) -> tuple[np.ndarray, ...]:
    """∂(x_d, y_d)/∂(x, y) of :func:`distort_normalised` as (∂x_d/∂x, ∂x_d/∂y, ∂y_d/∂x,
    ∂y_d/∂y)."""
    r2 = x * x + y * y
    radial = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))
    dradial = d.k1 + r2 * (2 * d.k2 + 3 * d.k3 * r2)  # ∂radial/∂(r²)
    a = radial + 2 * x * x * dradial + 2 * d.p1 * y + 6 * d.p2 * x
    b = 2 * x * y * dradial + 2 * d.p1 * x + 2 * d.p2 * y
    c = 2 * x * y * dradial + 2 * d.p1 * x + 2 * d.p2 * y
    e = radial + 2 * y * y * dradial + 6 * d.p1 * y + 2 * d.p2 * x
    return a, b, c, e


def undistort_normalised(xy_d: ArrayLike, d: BrownConrady, *, tol: float = 1e-12) -> np.ndarray:
    """Distorted normalised coordinates (..., 2) → ideal ones: Newton's method from the
    distorted point itself (converges in a few steps for any lens that keeps the image
    monotonic; a point beyond the model's fold is NaN)."""
    target = np.asarray(xy_d, float)
    p = target.copy()
    for _ in range(50):
        f = distort_normalised(p, d) - target
        a, b, c, e = _jacobian(p[..., 0], p[..., 1], d)
        det = a * e - b * c
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (e * f[..., 0] - b * f[..., 1]) / det
            dy = (-c * f[..., 0] + a * f[..., 1]) / det
        p = p - np.stack([dx, dy], axis=-1)
        finite = np.isfinite(f)
        if not finite.any() or np.abs(f[finite]).max() < tol:
            break
    with np.errstate(invalid="ignore"):
        miss = np.abs(distort_normalised(p, d) - target).max(axis=-1) > 1e-9
    p[~np.isfinite(p).all(axis=-1) | miss] = np.nan
    return p


def distort_px(uv: ArrayLike, d: BrownConrady, focal_px, principal_px) -> np.ndarray:
    """Ideal (pinhole) pixel coordinates → where the distorting lens images them."""
    f = np.broadcast_to(np.asarray(focal_px, float), (2,))
    c = np.asarray(principal_px, float)
    return distort_normalised((np.asarray(uv, float) - c) / f, d) * f + c


def undistort_px(uv: ArrayLike, d: BrownConrady, focal_px, principal_px) -> np.ndarray:
    """Pixel coordinates on a distorted image → where an ideal pinhole would have them."""
    f = np.broadcast_to(np.asarray(focal_px, float), (2,))
    c = np.asarray(principal_px, float)
    return undistort_normalised((np.asarray(uv, float) - c) / f, d) * f + c


def distortion_jacobian(xy: ArrayLike, d: BrownConrady) -> np.ndarray:
    """(..., 2, 2) ∂(x_d, y_d)/∂(x, y) at ideal normalised coordinates ``xy``: how the lens
    stretches a small motion of the image (pixels per pixel)."""
    p = np.asarray(xy, float)
    a, b, c, e = _jacobian(p[..., 0], p[..., 1], d)
    return np.stack([np.stack([a, b], axis=-1), np.stack([c, e], axis=-1)], axis=-2)
