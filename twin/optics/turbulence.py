"""Optical turbulence (heat haze) along the camera's lines of sight: Kolmogorov theory.

The refractive-index fluctuations of a path with structure constant Cn²(z) (m^-2/3; z from
the camera's aperture towards the marker) give each marker's image a random motion — the
aperture-averaged wavefront gradient (G-tilt, what an image centroid measures) — and
widen its short-exposure image. For a point source (spherical wave) at distance L seen
through an aperture of diameter D, a thin layer at z acts on a ray bundle of diameter
D (1 − z/L), and its gradient reaches the aperture scaled by (1 − z/L), so the per-axis
G-tilt variance is

    σ² = C_G D^(−1/3) ∫₀^L Cn²(z) (1 − z/L)^(5/3) dz,      C_G = 2π² · 0.033 · 2^(1/3) · I,

I = ∫₀^∞ x^(−2/3) [2 J₁(x)/x]² dx (the aperture filter), C_G = 2.84: for constant Cn² the
spherical wave's 3/8 L gives 1.06 Cn² L D^(−1/3) (the 2.91 often quoted is the Z-tilt's
3.04 rounded between the two; refs. [1], [2]). Two markers whose lines of sight part at an
angle Δθ share a layer at z over a separation s = z Δθ; their tilt covariance is the same
integral with the two filters and the phase spectrum's Bessel kernel J₀(κs) ∓ J₂(κs)
(longitudinal/transverse to the separation, ref. [3]). Turbulence at the camera moves
every marker together; near the markers each moves on its own. In time, the layers are
carried across the lines of sight by the crosswind (frozen flow, Taylor).

References
----------
.. [1] D. L. Fried, "Statistics of a geometric representation of wavefront distortion",
   J. Opt. Soc. Am. 55 (1965) 1427–1435.
.. [2] R. J. Sasiela, *Electromagnetic Wave Propagation in Turbulence*, 2nd ed., SPIE, 2007,
   ch. 6 (tilt, G- and Z-tilt, spherical-wave weighting).
.. [3] G. A. Tyler, "Bandwidth considerations for tracking through turbulence", J. Opt.
   Soc. Am. A 11 (1994) 358–367 (tilt correlation, frozen flow).
"""

from __future__ import annotations

from functools import cache

import numpy as np
from scipy import integrate, special

#: Kolmogorov's constant of the refractive-index spectrum, 0.033 Cn² κ^(−11/3).
KOLMOGOROV = 0.033


@cache
def g_tilt_constant() -> float:
    """C_G of the per-axis plane-wave G-tilt variance C_G Cn² L D^(−1/3) (≈ 2.84)."""

    def f(x: float) -> float:
        return x ** (-2 / 3) * (2 * special.j1(x) / x) ** 2

    head, _ = integrate.quad(f, 0.0, 60.0, limit=400)
    tail, _ = integrate.quad(f, 60.0, 6000.0, limit=4000)
    return float(2 * np.pi**2 * KOLMOGOROV * 2 ** (1 / 3) * (head + tail))


def tilt_variance_rad2(
    z_m: np.ndarray,
    cn2_m23: np.ndarray,
    path_m: float,
    aperture_m: float,
    outer_scale_m: float = np.inf,
) -> float:
    """Per-axis G-tilt variance (rad²) of a point at ``path_m`` seen through an aperture
    ``aperture_m`` wide, for the profile Cn²(z) sampled at ``z_m`` (trapezoid rule).
    Kolmogorov (closed form) with an infinite ``outer_scale_m``, else von Kármán's
    spectrum (κ² + κ₀²)^(−11/6), κ₀ = 2π/L₀, integrated numerically."""
    if np.isfinite(outer_scale_m):
        return tilt_covariance_rad2(
            z_m, cn2_m23, (path_m, path_m), 0.0, aperture_m, outer_scale_m=outer_scale_m
        )
    z = np.asarray(z_m, float)
    w = np.clip(1 - z / path_m, 0.0, None) ** (5 / 3)
    return float(g_tilt_constant() * aperture_m ** (-1 / 3) * np.trapezoid(cn2_m23 * w, z))


def fried_parameter_m(
    z_m: np.ndarray, cn2_m23: np.ndarray, path_m: float, wavelength_m: float
) -> float:
    """Spherical-wave Fried parameter r₀ = (0.423 k² ∫ Cn² (1 − z/L)^(5/3) dz)^(−3/5)."""
    k = 2 * np.pi / wavelength_m
    w = np.clip(1 - np.asarray(z_m, float) / path_m, 0.0, None) ** (5 / 3)
    integral = float(np.trapezoid(np.asarray(cn2_m23, float) * w, z_m))
    return float("inf") if integral <= 0 else (0.423 * k**2 * integral) ** (-3 / 5)


def short_exposure_residual_rad2(r0_m: float, aperture_m: float) -> float:
    """Wavefront variance left over the aperture once the tilt is removed (what widens a
    short-exposure image): 0.134 (D/r₀)^(5/3) rad² (Noll 1976); ≪ 1 means the image
    stays diffraction-limited (Strehl ≈ e^(−σ²)) and the whole effect is image motion."""
    return 0.0 if not np.isfinite(r0_m) else float(0.134 * (aperture_m / r0_m) ** (5 / 3))


def short_exposure_blur_m(r0_m: float, aperture_m: float, wavelength_m: float) -> float:
    """Turbulence-induced width of the tilt-free (short-exposure) image, as an angle (rad):
    Fried's λ/r₀ √(1 − 0.37 (r₀/D)^(1/3)) for an aperture wider than r₀; 0 below it (see
    :func:`short_exposure_residual_rad2`)."""
    if not np.isfinite(r0_m) or aperture_m < r0_m:
        return 0.0
    return float(wavelength_m / r0_m * np.sqrt(1 - 0.37 * (r0_m / aperture_m) ** (1 / 3)))


#: Log-spaced wavenumbers of the covariance integral, 1e-9 … 2e3 per aperture radius (60 a
#: decade: within 1e-4 of 3,000 samples on the field girder's markers, 4× faster).
KAPPA_SAMPLES = 740


def tilt_covariance_rad2(
    z_m: np.ndarray,
    cn2_m23: np.ndarray,
    paths_m: tuple[float, float],
    separation_rad: float,
    aperture_m: float,
    *,
    longitudinal: bool = True,
    outer_scale_m: float = np.inf,
) -> float:
    """Covariance (rad²) of two markers' tilts along one axis: markers at ``paths_m``,
    lines of sight ``separation_rad`` apart, the axis along (``longitudinal``) or across
    their separation. Equals :func:`tilt_variance_rad2` for one marker with itself."""
    z = np.asarray(z_m, float)
    l1, l2 = paths_m
    r1 = aperture_m / 2 * np.clip(1 - z / l1, 0.0, None)
    r2 = aperture_m / 2 * np.clip(1 - z / l2, 0.0, None)
    kappa = np.geomspace(1e-9, 2e3, KAPPA_SAMPLES) / (aperture_m / 2)
    sign = -1.0 if longitudinal else 1.0
    x = kappa[None, :] * (z * separation_rad)[:, None]  # κ s, (z, κ)
    j0 = special.j0(x)
    j2 = np.where(x > 1e-8, 2 * special.j1(x) / np.where(x > 1e-8, x, 1.0) - j0, 0.0)
    a1 = _disc(kappa[None, :] * r1[:, None])
    a2 = _disc(kappa[None, :] * r2[:, None])
    integrand = kappa**3 * spectrum(kappa, outer_scale_m) * a1 * a2 * (j0 + sign * j2)
    out = np.where((r1 > 0) & (r2 > 0), np.trapezoid(integrand, kappa, axis=1), 0.0)
    weight = np.clip(1 - z / l1, 0.0, None) * np.clip(1 - z / l2, 0.0, None)
    return float(2 * np.pi**2 * KOLMOGOROV * np.trapezoid(cn2_m23 * weight * out, z))


def spectrum(kappa: np.ndarray, outer_scale_m: float = np.inf) -> np.ndarray:
    """Shape of the refractive-index spectrum: κ^(−11/3) (Kolmogorov) or, with a finite
    outer scale L₀, von Kármán's (κ² + (2π/L₀)²)^(−11/6)."""
    k0 = 2 * np.pi / outer_scale_m if np.isfinite(outer_scale_m) else 0.0
    return (np.asarray(kappa, float) ** 2 + k0**2) ** (-11 / 6)


def _disc(x: np.ndarray) -> np.ndarray:
    """Fourier transform of a uniform disc, 2 J₁(x)/x (1 at 0)."""
    x = np.asarray(x, float)
    safe = np.where(x > 1e-8, x, 1.0)
    return np.where(x > 1e-8, 2 * special.j1(safe) / safe, 1.0)
