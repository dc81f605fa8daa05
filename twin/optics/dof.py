"""Depth of field, blur circle, apparent marker diameter and image overlap.

All lengths are in metres (blur and diameters on the sensor are metres too; divide by
the pixel pitch for pixels). Functions accept NumPy arrays and broadcast.

References
----------
Thesis ch. 3, §3.2.3, Eqs. (3.1)–(3.6); ch. 2, Eqs. (2.1)–(2.3) are the same relations
with other symbols (D_p = D_N, D_d = D_F, D_f = D, N = F).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def _check_lens(focal_length_m: ArrayLike, f_number: ArrayLike, focus_distance_m: ArrayLike):
    f = np.asarray(focal_length_m, dtype=float)
    n = np.asarray(f_number, dtype=float)
    d = np.asarray(focus_distance_m, dtype=float)
    if np.any(f <= 0):
        raise ValueError("focal length must be > 0")
    if np.any(n < 1):
        raise ValueError("F-number must be >= 1")
    if np.any(d <= f):
        raise ValueError("focus distance must exceed the focal length")
    return f, n, d


def depth_of_field(
    focal_length_m: ArrayLike,
    f_number: ArrayLike,
    focus_distance_m: ArrayLike,
    blur_m: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Near and far limits and depth of field for a permissible blur circle.

    Eqs. (3.2), (3.3) and (3.1) (= Eqs. (2.2), (2.3), 2.1). These assume the focus distance
    D is much larger than f (they replace D − f by D); see :func:`depth_of_field_exact`.

    Parameters
    ----------
    focal_length_m, f_number, focus_distance_m : array_like
        Lens focal length f, aperture number F and focus distance D.
    blur_m : array_like
        Permissible blur-circle diameter ε on the sensor, in metres.

    Returns
    -------
    near_m, far_m, depth_m : numpy.ndarray
        D_N, D_F and ΔD = D_F − D_N. ``far_m`` (and the depth) is ``inf`` at or beyond
        the hyperfocal condition f² ≤ εFD.
    """
    f, n, d = _check_lens(focal_length_m, f_number, focus_distance_m)
    e = np.asarray(blur_m, dtype=float)
    if np.any(e < 0):
        raise ValueError("blur diameter must be >= 0")
    near = d - e * n * d**2 / (f**2 + e * n * d)
    den = f**2 - e * n * d
    with np.errstate(divide="ignore"):
        far = np.where(den > 0, d + e * n * d**2 / np.where(den > 0, den, 1.0), np.inf)
    return near, far, far - near


def depth_of_field_exact(
    focal_length_m: ArrayLike,
    f_number: ArrayLike,
    focus_distance_m: ArrayLike,
    blur_m: ArrayLike,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth-of-field limits that solve Eq. (3.4) ε(d) = ε exactly (thin lens).

    Eqs. (3.2)–(3.3) write D for D − f; this is the thin-lens solution they approximate.

    Parameters
    ----------
    focal_length_m, f_number, focus_distance_m : array_like
        f, F and D.
    blur_m : array_like
        Permissible blur ε on the sensor.

    Returns
    -------
    near_m, far_m, depth_m : numpy.ndarray
        d with ε(d) = ε on either side of D: d = f²D / (f² ± εF(D − f)); far is ``inf``
        past the hyperfocal distance.
    """
    f, n, d = _check_lens(focal_length_m, f_number, focus_distance_m)
    e = np.asarray(blur_m, dtype=float)
    k = e * n * (d - f)
    near = f**2 * d / (f**2 + k)
    den = f**2 - k
    with np.errstate(divide="ignore"):
        far = np.where(den > 0, f**2 * d / np.where(den > 0, den, 1.0), np.inf)
    return near, far, far - near


def blur_diameter(
    distance_m: ArrayLike,
    focal_length_m: ArrayLike,
    f_number: ArrayLike,
    focus_distance_m: ArrayLike,
) -> np.ndarray:
    """Blur-circle diameter on the sensor of a point at distance d, Eq. (3.4).

    Parameters
    ----------
    distance_m : array_like
        Object distance d (> 0).
    focal_length_m, f_number, focus_distance_m : array_like
        f, F and the focus distance D (> f).

    Returns
    -------
    ndarray
        ε(d) = (f² / F) · |D − d| / (d (D − f)) in metres; exact for a Gaussian thin lens
        focused at D (image distance v = fD/(D − f)), and ε(D) = 0.
    """
    f, n, dfoc = _check_lens(focal_length_m, f_number, focus_distance_m)
    d = np.asarray(distance_m, dtype=float)
    if np.any(d <= 0):
        raise ValueError("distance must be > 0")
    return f**2 / n * np.abs(dfoc - d) / (d * (dfoc - f))


def apparent_diameter(
    distance_m: ArrayLike,
    marker_diameter_m: ArrayLike,
    focal_length_m: ArrayLike,
    f_number: ArrayLike,
    focus_distance_m: ArrayLike,
    *,
    scale_model: str = "pinhole",
) -> np.ndarray:
    """Apparent diameter of a circular marker on the sensor, Eq. (3.5).

    φ_i = (f / D_i) Φ + ε(D_i). The printed form of Eq. (3.5) mixes d and D inside the
    bracket; this uses ε of Eq. (3.4), which is what Table 3.3's closest diameters follow.

    Parameters
    ----------
    distance_m : array_like
        Optical path length D_i from the lens to the marker.
    marker_diameter_m : array_like
        Physical marker diameter Φ.
    scale_model : {"pinhole", "thin_lens"}
        ``"pinhole"`` scales Φ by f/D_i as the thesis does; ``"thin_lens"`` by v/D_i.
    """
    d = np.asarray(distance_m, dtype=float)
    mag = image_scale(d, focal_length_m, focus_distance_m, model=scale_model)
    return mag * np.asarray(marker_diameter_m, dtype=float) + blur_diameter(
        d, focal_length_m, f_number, focus_distance_m
    )


def image_scale(
    distance_m: ArrayLike,
    focal_length_m: ArrayLike,
    focus_distance_m: ArrayLike,
    *,
    model: str = "pinhole",
) -> np.ndarray:
    """Image size per object size (sensor metres per object metre) at distance d.

    Parameters
    ----------
    distance_m, focal_length_m, focus_distance_m : array_like
        d, f and D.
    model : {"pinhole", "thin_lens"}
        ``"pinhole"``: f/d, the thesis's model [Eqs. (2.6), (3.5)]. ``"thin_lens"``: v/d
        with v = fD/(D − f), a Gaussian thin lens focused at D (larger by D/(D − f)).

    Returns
    -------
    ndarray
    """
    f = np.asarray(focal_length_m, dtype=float)
    d = np.asarray(distance_m, dtype=float)
    if model == "pinhole":
        return f / d
    if model == "thin_lens":
        return image_distance(f, focus_distance_m) / d
    raise ValueError(f"unknown scale model {model!r} (use 'pinhole' or 'thin_lens')")


def image_distance(focal_length_m: ArrayLike, focus_distance_m: ArrayLike) -> np.ndarray:
    """Lens-to-sensor distance of a thin lens focused at D: v = fD / (D − f)."""
    f = np.asarray(focal_length_m, dtype=float)
    d = np.asarray(focus_distance_m, dtype=float)
    if np.any(d <= f):
        raise ValueError("focus distance must exceed the focal length")
    return f * d / (d - f)


def images_overlap(
    position_i_m: ArrayLike,
    position_j_m: ArrayLike,
    diameter_i_m: ArrayLike,
    diameter_j_m: ArrayLike,
) -> np.ndarray:
    """True where two marker images violate the non-overlap condition, Eq. (3.6).

    Parameters
    ----------
    position_i_m, position_j_m : array_like
        Image positions x_i, x_j along the sensor.
    diameter_i_m, diameter_j_m : array_like
        Apparent diameters φ_i, φ_j (Eq. 3.5).

    Returns
    -------
    ndarray of bool
        The images are apart when |x_i − x_j| ≥ (φ_i + φ_j)/2; any consistent unit works
        (metres on the sensor or pixels).
    """
    xi = np.asarray(position_i_m, dtype=float)
    xj = np.asarray(position_j_m, dtype=float)
    sep = np.linalg.norm(xi - xj, axis=-1)
    return sep < (np.asarray(diameter_i_m, float) + np.asarray(diameter_j_m, float)) / 2


def focus_for_blur(
    distance_m: ArrayLike,
    blur_m: ArrayLike,
    focal_length_m: ArrayLike,
    f_number: ArrayLike,
    *,
    side: str = "near",
) -> np.ndarray:
    """Focus distance D that gives a point at distance d the blur ε: Eq. (3.4) inverted.

    Parameters
    ----------
    distance_m, blur_m, focal_length_m, f_number : array_like
        d, ε, f and F.
    side : {"near", "far"}
        ``"near"`` focuses in front of the point (D < d), always possible:
        D = d f (f + εF) / (f² + εFd). ``"far"`` focuses behind it (D > d),
        D = d f (f − εF) / (f² − εFd), possible only while ε < f² / (F d), the blur of a
        lens focused at infinity (else ``inf``).

    Returns
    -------
    ndarray
    """
    f = np.asarray(focal_length_m, float)
    n = np.asarray(f_number, float)
    d = np.asarray(distance_m, float)
    e = np.asarray(blur_m, float)
    if np.any(e < 0) or np.any(d <= f):
        raise ValueError("blur must be >= 0 and the distance beyond the focal length")
    if side == "near":
        return d * f * (f + e * n) / (f**2 + e * n * d)
    if side == "far":
        den = f**2 - e * n * d
        return np.where(den > 0, d * f * (f - e * n) / np.where(den > 0, den, 1.0), np.inf)
    raise ValueError(f"side must be 'near' or 'far' (got {side!r})")
