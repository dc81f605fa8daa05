"""A straight, blurred edge imaged by square pixels, in closed form: the ground truth of
the sharp-edge DIC tests and an independent (model-fitting) tracker for real edges."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import norm


def _phi_integral(z: np.ndarray) -> np.ndarray:
    """∫ Φ(t) dt from −∞ to z: z Φ(z) + φ(z)."""
    return z * norm.cdf(z) + norm.pdf(z)


def edge_profile(rows: np.ndarray, edge_px: float, sigma_px: float, lo: float, hi: float):
    """Mean over each pixel [k − ½, k + ½] of lo + (hi − lo) Φ((y − edge)/σ): a step at
    ``edge_px`` blurred by a Gaussian of ``sigma_px``, integrated by the pixel."""
    a = (rows - 0.5 - edge_px) / sigma_px
    b = (rows + 0.5 - edge_px) / sigma_px
    return lo + (hi - lo) * (_phi_integral(b) - _phi_integral(a)) * sigma_px


def edge_image(edge_px: float, sigma_px: float, shape=(40, 60), lo=5.0, hi=200.0):
    """A horizontal edge at row ``edge_px`` across the whole image (float)."""
    rows = np.arange(shape[0], dtype=float)[:, None]
    return np.repeat(edge_profile(rows, edge_px, sigma_px, lo, hi), shape[1], axis=1)


def fit_edge(profile: np.ndarray, rows: np.ndarray, start: tuple) -> np.ndarray:
    """Least-squares (edge_px, sigma_px, lo, hi) of a measured column profile."""
    return least_squares(lambda p: edge_profile(rows, *p) - profile, start).x
