"""Scaling factors: millimetres of marker motion per pixel of image motion.

References
----------
Thesis Eqs. (2.6)–(2.8) (perpendicular and slant-compensated factors) and Eq. (3.12)
(look-up table s(D) built from calibration points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from twin.optics.dof import image_scale


def perpendicular_scaling_factor(
    distance_m: ArrayLike,
    focal_length_m: ArrayLike,
    pixel_pitch_m: ArrayLike,
    *,
    focus_distance_m: ArrayLike | None = None,
    model: str = "pinhole",
) -> np.ndarray:
    """Object metres per pixel for motion perpendicular to the line of sight, Eq. (2.6).

    C = V r / (f N) = p r / f with p = V/N the pixel pitch (sensor width over pixels).
    With ``model="thin_lens"`` f is replaced by the image distance v = fD/(D − f).

    Returns
    -------
    numpy.ndarray
        Metres per pixel (multiply by 1e3 for the thesis's mm/px).
    """
    if model == "thin_lens" and focus_distance_m is None:
        raise ValueError("the thin-lens model needs focus_distance_m")
    mag = image_scale(
        distance_m,
        focal_length_m,
        focus_distance_m if focus_distance_m is not None else np.inf,
        model=model,
    )
    return np.asarray(pixel_pitch_m, dtype=float) / mag


def slant_cosine(line_of_sight: ArrayLike, axis: ArrayLike) -> np.ndarray:
    """Fraction of a unit motion along ``axis`` that is perpendicular to the line of sight.

    sqrt(1 − (ŝ·â)²). For the vertical axis this is cos φ of Eq. (2.7), φ the elevation of
    the line of sight; for the lateral axis it is sqrt(1 − cos²θ cos²φ) of Eq. (2.8), θ
    the plan angle between the line of sight and the lateral axis.
    """
    s = np.asarray(line_of_sight, dtype=float)
    s = s / np.linalg.norm(s, axis=-1, keepdims=True)
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    c = np.sum(s * a, axis=-1)
    return np.sqrt(np.clip(1.0 - c**2, 0.0, 1.0))


def slant_scaling_factors(
    frontal_m: ArrayLike,
    lateral_m: ArrayLike,
    vertical_m: ArrayLike,
    focal_length_m: ArrayLike,
    pixel_pitch_m: ArrayLike,
    *,
    focus_distance_m: ArrayLike | None = None,
    model: str = "pinhole",
) -> tuple[np.ndarray, np.ndarray]:
    """Slant-compensated lateral and vertical scaling factors, Eqs. (2.7)–(2.8).

    SF_v = C_v / cos φ and SF_l = C_l / sqrt(1 − cos²θ cos²φ), with C from Eq. (2.6) at
    the marker distance r = sqrt(d_f² + d_l² + d_v²).

    Parameters
    ----------
    frontal_m, lateral_m, vertical_m : array_like
        Distances d_f (along the bridge axis), d_l and d_v from the camera to the marker.

    Returns
    -------
    sf_lateral, sf_vertical : numpy.ndarray
        Metres per pixel.
    """
    df = np.asarray(frontal_m, dtype=float)
    dl = np.asarray(lateral_m, dtype=float)
    dv = np.asarray(vertical_m, dtype=float)
    s = np.stack(np.broadcast_arrays(dl, dv, df), axis=-1)
    r = np.linalg.norm(s, axis=-1)
    c = perpendicular_scaling_factor(
        r, focal_length_m, pixel_pitch_m, focus_distance_m=focus_distance_m, model=model
    )
    sf_l = c / slant_cosine(s, [1.0, 0.0, 0.0])
    sf_v = c / slant_cosine(s, [0.0, 1.0, 0.0])
    return sf_l, sf_v


@dataclass(frozen=True)
class ScaleLookup:
    """Look-up table s(D) of scaling factor against optical path length, Eq. (3.12).

    Built from calibration points (D_k, s_k), e.g. a marker moved a known distance on an
    optical stage at several distances (Fig. 3.13). ``kind="linear"`` fits s = a + bD by
    least squares (the thesis found s to vary linearly); ``kind="interpolate"`` joins the
    points piecewise linearly and extends the end segments.
    """

    distances_m: tuple[float, ...]
    scale_m_per_px: tuple[float, ...]
    kind: str = "linear"

    def __post_init__(self) -> None:
        d = np.asarray(self.distances_m, dtype=float)
        s = np.asarray(self.scale_m_per_px, dtype=float)
        if d.shape != s.shape or d.ndim != 1:
            raise ValueError("distances and scaling factors must be 1-D and of equal length")
        if d.size < 2:
            raise ValueError("a look-up table needs at least two calibration points")
        if np.any(s <= 0) or np.any(d <= 0):
            raise ValueError("distances and scaling factors must be > 0")
        if self.kind == "linear" and np.ptp(d) < 1e-3:
            raise ValueError("a linear look-up needs calibration distances spread over >= 1 mm")
        if self.kind == "interpolate" and np.any(np.diff(np.sort(d)) < 1e-3):
            raise ValueError("interpolated calibration distances must be at least 1 mm apart")
        if self.kind not in ("linear", "interpolate"):
            raise ValueError(f"unknown look-up kind {self.kind!r} (use 'linear' or 'interpolate')")

    @classmethod
    def from_points(
        cls, distances_m: ArrayLike, scale_m_per_px: ArrayLike, *, kind: str = "linear"
    ) -> ScaleLookup:
        """Build a table from calibration points (any order)."""
        d = np.asarray(distances_m, dtype=float).ravel()
        s = np.asarray(scale_m_per_px, dtype=float).ravel()
        order = np.argsort(d)
        return cls(tuple(d[order]), tuple(s[order]), kind)

    @property
    def coefficients(self) -> tuple[float, float]:
        """Intercept a (m/px) and slope b (1/px) of the least-squares line s = a + bD."""
        b, a = np.polyfit(self.distances_m, self.scale_m_per_px, 1)
        return float(a), float(b)

    def __call__(self, distance_m: ArrayLike) -> np.ndarray:
        """Scaling factor s(D) in metres per pixel."""
        d = np.asarray(distance_m, dtype=float)
        if self.kind == "linear":
            a, b = self.coefficients
            return a + b * d
        x = np.asarray(self.distances_m)
        y = np.asarray(self.scale_m_per_px)
        out = np.interp(d, x, y)
        lo, hi = d < x[0], d > x[-1]
        out = np.where(lo, y[0] + (d - x[0]) * (y[1] - y[0]) / (x[1] - x[0]), out)
        return np.where(hi, y[-1] + (d - x[-1]) * (y[-1] - y[-2]) / (x[-1] - x[-2]), out)

    def to_physical(self, distance_m: ArrayLike, pixels: ArrayLike) -> np.ndarray:
        """Physical displacement (metres) of image motion ``pixels``: (X, Y) = s(D)·(x, y)."""
        return self(distance_m)[..., None] * np.asarray(pixels, dtype=float)
