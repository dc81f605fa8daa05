"""Sub-pixel subset registration: inverse-compositional Gauss–Newton (IC-GN) on a bicubic
B-spline interpolant, first-order (affine) shape function, ZNSSD criterion.

The reference subset's values and gradients are taken at integer pixels (no
interpolation); only the current frame is interpolated, by a cubic B-spline fitted to a
window around the subset (``scipy.ndimage.spline_filter``), which — unlike a cubic
convolution kernel tabulated at 1/32 px — carries no phase-dependent bias worth
measuring (tests/test_dic.py: |gain − 1| and the systematic error against sub-pixel shift).
The shape function maps a reference point at (Δx, Δy) from the subset centre to
(x₀ + u + (1 + u_x)Δx + u_yΔy, y₀ + v + v_xΔx + (1 + v_y)Δy); each step composes the
warp with the inverse of the increment (Baker & Matthews 2004).

References
----------
.. [1] B. Pan, K. Li and W. Tong, "Fast, robust and accurate digital image correlation
   calculation without redundant computations", Exp. Mech. 53, 1277–1289, 2013.
.. [2] S. Baker and I. Matthews, "Lucas-Kanade 20 years on: a unifying framework",
   Int. J. Comput. Vis. 56(3), 221–255, 2004.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage


@lru_cache(maxsize=1)
def _bspline_kernel():
    """The compiled sampler and IC-GN steps (:mod:`twin.tracking.bspline_kernels`, Numba,
    compiled on first use and cached on disk); None without Numba (then scipy's
    map_coordinates and a NumPy loop do the same, several times slower)."""
    try:
        from twin.tracking import bspline_kernels
    except ImportError:  # pragma: no cover - numba is a dependency
        return None
    return bspline_kernels.sample, bspline_kernels.steps


def sample_bspline(coeffs: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Values of the cubic B-spline with coefficients ``coeffs`` at interior points
    (x, y) (at least one coefficient from every border): the compiled kernel, or
    ``scipy.ndimage.map_coordinates`` (the same interpolant) without Numba."""
    kernels = _bspline_kernel()
    if kernels is None:  # pragma: no cover - numba is a dependency
        return ndimage.map_coordinates(coeffs, [ys, xs], order=3, prefilter=False, mode="mirror")
    return kernels[0](coeffs, np.ascontiguousarray(xs, float), np.ascontiguousarray(ys, float))


@dataclass(frozen=True)
class ReferenceSubset:
    """A square subset of the reference frame, prepared for IC-GN."""

    centre: tuple[int, int]  # (x, y) integer pixel of the subset centre
    half: int  # the subset is 2·half + 1 px wide
    dx: np.ndarray  # (N,) offsets from the centre
    dy: np.ndarray
    zero_mean: np.ndarray  # (N,) f − f̄
    norm: float  # √Σ(f − f̄)²
    steepest: np.ndarray  # (N, 6)
    hessian_inv: np.ndarray  # (6, 6)
    #: Smaller over larger eigenvalue of the gradient matrix Σ∇f∇fᵀ (1: texture in every
    #: direction; 0: an edge or a blank, translation along it unobservable).
    conditioning: float
    #: Unit vector of the least observable direction (along an edge).
    weak_axis: tuple[float, float]

    @property
    def size(self) -> int:
        return 2 * self.half + 1


def _gradient(a: np.ndarray, axis: int) -> np.ndarray:
    """Fourth-order central difference (−f₊₂ + 8f₊₁ − 8f₋₁ + f₋₂)/12 of the interior."""
    s = [slice(2, -2), slice(2, -2)]
    out = np.zeros_like(a[2:-2, 2:-2])
    for shift, w in ((2, -1.0), (1, 8.0), (-1, -8.0), (-2, 1.0)):
        idx = list(s)
        idx[axis] = slice(2 + shift, a.shape[axis] - 2 + shift)
        out += w * a[tuple(idx)]
    return out / 12.0


def reference_subset(reference: np.ndarray, x: int, y: int, half: int) -> ReferenceSubset | None:
    """The subset of ``reference`` centred on pixel (x, y), or None where it (with the two
    pixels the gradient needs) leaves the frame or holds no texture at all."""
    h, w = reference.shape
    if x - half - 2 < 0 or y - half - 2 < 0 or x + half + 3 > w or y + half + 3 > h:
        return None
    big = np.asarray(reference[y - half - 2 : y + half + 3, x - half - 2 : x + half + 3], float)
    f = big[2:-2, 2:-2]
    fx, fy = _gradient(big, 1), _gradient(big, 0)
    zero_mean = (f - f.mean()).ravel()
    norm = float(np.sqrt(zero_mean @ zero_mean))
    if norm == 0:
        return None
    yy, xx = np.mgrid[-half : half + 1, -half : half + 1]
    dx, dy = xx.ravel().astype(float), yy.ravel().astype(float)
    gx, gy = fx.ravel(), fy.ravel()
    sd = np.stack([gx, gx * dx, gx * dy, gy, gy * dx, gy * dy], axis=1)
    hess = sd.T @ sd
    grad = np.array([[gx @ gx, gx @ gy], [gx @ gy, gy @ gy]])
    lam, vec = np.linalg.eigh(grad)
    cond = float(lam[0] / lam[1]) if lam[1] > 0 else 0.0
    hess_inv = np.linalg.pinv(hess, hermitian=True)
    return ReferenceSubset(
        (int(x), int(y)),
        int(half),
        dx,
        dy,
        zero_mean,
        norm,
        sd,
        hess_inv,
        cond,
        (float(vec[0, 0]), float(vec[1, 0])),
    )


@dataclass(frozen=True)
class Registration:
    """Where a reference subset lies in a frame."""

    u: float  # displacement of the subset centre, px
    v: float
    zncc: float  # zero-normalised cross-correlation at the solution (1 − ZNSSD/2)
    iterations: int
    converged: bool
    inside: bool  # the warped subset stayed inside the frame


def _warp(p: np.ndarray) -> np.ndarray:
    u, ux, uy, v, vx, vy = p
    return np.array([[1 + ux, uy, u], [vx, 1 + vy, v], [0.0, 0.0, 1.0]])


def _spline_window(img: np.ndarray, x0: int, y0: int, size: int) -> tuple[np.ndarray, tuple]:
    """Cubic B-spline coefficients of the frame's window at (x0, y0), clipped to the frame,
    and the window's origin."""
    h, w = img.shape
    # shifted (not clipped) to stay inside the frame, so it keeps its size (at most the
    # frame's)
    sx, sy = min(size, w), min(size, h)
    xa, ya = max(min(x0, w - sx), 0), max(min(y0, h - sy), 0)
    window = np.asarray(img[ya : ya + sy, xa : xa + sx], float)
    return ndimage.spline_filter(window, order=3, mode="mirror"), (xa, ya)


def _fits(coeffs: np.ndarray, origin: tuple, xmin, xmax, ymin, ymax) -> bool:
    """Whether every sample point has the 4 × 4 coefficients its cubic B-spline needs
    (taps at ⌊x⌋ − 1 … ⌊x⌋ + 2 inside the window)."""
    return (
        xmin - origin[0] >= 1
        and ymin - origin[1] >= 1
        and xmax - origin[0] < coeffs.shape[1] - 2
        and ymax - origin[1] < coeffs.shape[0] - 2
    )


def _register_compiled(
    img: np.ndarray,
    subset: ReferenceSubset,
    p: np.ndarray,
    h_inv: np.ndarray,
    steps,
    max_iterations: int,
    tolerance_px: float,
    reach: int,
) -> Registration:
    """:func:`register`'s loop in the compiled kernel, which returns only to move the
    B-spline window (or to end)."""
    h, w = img.shape
    cx, cy = subset.centre
    sd = subset.steepest
    sd_f0, sd_one = sd.T @ subset.zero_mean, sd.sum(axis=0)
    coeffs, origin = np.zeros((1, 1)), (-(10**9), -(10**9))
    done, moved = 0, 0
    while done < max_iterations:
        status, n, zncc = steps(
            coeffs,
            float(origin[0]),
            float(origin[1]),
            float(cx),
            float(cy),
            p,
            subset.dx,
            subset.dy,
            subset.zero_mean,
            subset.norm,
            sd,
            sd_f0,
            sd_one,
            h_inv,
            max_iterations - done,
            tolerance_px,
            float(subset.half),
            w,
            h,
        )
        done += n
        if status == 1 and moved < max_iterations:  # the subset needs a (new) window
            moved += 1
            x0, y0 = int(np.floor(cx + p[0])) - reach, int(np.floor(cy + p[3])) - reach
            new, new_origin = _spline_window(img, x0, y0, 2 * reach + 2)
            if new_origin == origin and new.shape == coeffs.shape:
                return Registration(np.nan, np.nan, 0.0, done, False, True)  # cannot fit
            coeffs, origin = new, new_origin
            continue
        if status == 2:
            return Registration(p[0], p[3], 0.0, done, False, False)
        if status in (3, 4):
            return Registration(np.nan, np.nan, 0.0, done, False, True)
        return Registration(float(p[0]), float(p[3]), float(zncc), done, status == 0, True)
    return Registration(float(p[0]), float(p[3]), 0.0, done, False, True)


def _inverse_affine(m: np.ndarray) -> np.ndarray:
    """Inverse of a 3 × 3 affine matrix (2 × 2 block inverted in closed form)."""
    a, b, c, d = m[0, 0], m[0, 1], m[1, 0], m[1, 1]
    det = a * d - b * c
    if det == 0:
        return np.full((3, 3), np.nan)
    inv = np.array([[d, -b], [-c, a]]) / det
    out = np.eye(3)
    out[:2, :2] = inv
    out[:2, 2] = -inv @ m[:2, 2]
    return out


def _params(w: np.ndarray) -> np.ndarray:
    return np.array([w[0, 2], w[0, 0] - 1, w[0, 1], w[1, 2], w[1, 0], w[1, 1] - 1])


def register(
    image: np.ndarray,
    subset: ReferenceSubset,
    guess_uv: tuple[float, float],
    *,
    max_iterations: int = 40,
    tolerance_px: float = 1e-3,
    only: str | None = None,
) -> Registration:
    """IC-GN registration of ``subset`` in ``image`` from a displacement guess.

    Parameters
    ----------
    image : (H, W) ndarray
        The current frame.
    subset : ReferenceSubset
        From :func:`reference_subset` on the reference frame.
    guess_uv : (float, float)
        Starting displacement of the subset centre (px), within about a pixel (an integer
        correlation search gives one).
    max_iterations : int
        Largest number of Gauss–Newton steps.
    tolerance_px : float
        Stop when the increment moves no subset pixel by more than this.
    only : {"x", "y"}, optional
        Solve for the displacement along this axis only (u, u_x, u_y or v, v_x, v_y), the
        other kept at the guess: for a subset textured across one direction only (an edge),
        whose motion along the edge is unobservable.

    Returns
    -------
    Registration
        Displacement of the centre, ZNCC, iterations, convergence.
    """
    img = np.asarray(image)  # cropped and made float per window below, never whole
    reach = subset.half + 6
    p = np.array([guess_uv[0], 0.0, 0.0, guess_uv[1], 0.0, 0.0])
    free = {"x": [0, 1, 2], "y": [3, 4, 5]}.get(only or "", list(range(6)))
    sd = subset.steepest[:, free]
    h_inv = subset.hessian_inv if len(free) == 6 else np.linalg.pinv(sd.T @ sd, hermitian=True)
    kernels = _bspline_kernel()
    if kernels is not None:
        full = np.zeros((6, 6))
        full[np.ix_(free, free)] = h_inv
        return _register_compiled(
            img, subset, p, full, kernels[1], max_iterations, tolerance_px, reach
        )
    return _register_numpy(img, subset, p, free, sd, h_inv, max_iterations, tolerance_px, reach)


def _register_numpy(
    img: np.ndarray,
    subset: ReferenceSubset,
    p: np.ndarray,
    free: list[int],
    sd: np.ndarray,
    h_inv: np.ndarray,
    max_iterations: int,
    tolerance_px: float,
    reach: int,
) -> Registration:
    """:func:`register`'s loop in NumPy (without Numba): the same steps."""
    h, w = img.shape
    cx, cy = subset.centre
    coeffs, origin = None, (0, 0)
    corners = np.array([[-1.0, 1.0, -1.0, 1.0], [-1.0, -1.0, 1.0, 1.0]]) * subset.half
    g_norm, g_zero = 1.0, np.zeros_like(subset.zero_mean)
    for it in range(1, max_iterations + 1):
        x = cx + p[0] + (1 + p[1]) * subset.dx + p[2] * subset.dy
        y = cy + p[3] + p[4] * subset.dx + (1 + p[5]) * subset.dy
        # an affine map's extremes over the square subset lie at its corners
        xc = cx + p[0] + (1 + p[1]) * corners[0] + p[2] * corners[1]
        yc = cy + p[3] + p[4] * corners[0] + (1 + p[5]) * corners[1]
        xmin, xmax, ymin, ymax = xc.min(), xc.max(), yc.min(), yc.max()
        if xmin < 0 or ymin < 0 or xmax > w - 1 or ymax > h - 1:
            return Registration(p[0], p[3], 0.0, it, False, False)
        x0, y0 = int(np.floor(cx + p[0])) - reach, int(np.floor(cy + p[3])) - reach
        if coeffs is None or not _fits(coeffs, origin, xmin, xmax, ymin, ymax):
            coeffs, origin = _spline_window(img, x0, y0, 2 * reach + 2)
            if not _fits(coeffs, origin, xmin, xmax, ymin, ymax):
                # so deformed that it does not fit a window, or at the frame's very edge:
                # never sample outside the coefficients
                return Registration(np.nan, np.nan, 0.0, it, False, True)
        g = sample_bspline(coeffs, x - origin[0], y - origin[1])
        g_zero = g - g.mean()
        g_norm = float(np.sqrt(g_zero @ g_zero))
        if g_norm == 0:
            return Registration(p[0], p[3], 0.0, it, False, True)
        residual = subset.zero_mean - (subset.norm / g_norm) * g_zero
        dp = np.zeros(6)
        dp[free] = -h_inv @ (sd.T @ residual)
        p = _params(_warp(p) @ _inverse_affine(_warp(dp)))
        if not np.isfinite(p).all():  # a degenerate step (the warp collapsed): no match
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        step = abs(dp[0]) + abs(dp[3]) + subset.half * (np.abs(dp[[1, 2, 4, 5]]).sum())
        if step < tolerance_px:
            zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
            return Registration(float(p[0]), float(p[3]), zncc, it, True, True)
    zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
    return Registration(float(p[0]), float(p[3]), zncc, max_iterations, False, True)
