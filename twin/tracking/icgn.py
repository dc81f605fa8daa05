"""Sub-pixel subset registration: inverse-compositional Gauss–Newton (IC-GN) on a bicubic
B-spline interpolant, first-order (affine) shape function, ZNSSD criterion.

The reference subset's values and gradients are taken at integer pixels (no
interpolation); only the current frame is interpolated, by a cubic B-spline fitted to a
window around the subset (``scipy.ndimage.spline_filter``), which — unlike a cubic
convolution kernel tabulated at 1/32 px — carries no phase-dependent bias worth
measuring (tests/test_dic.py: |gain − 1| and the systematic error against sub-pixel shift).
Both images may first be smoothed by a small Gaussian (``prefilter_sigma_px``, Pan 2013):
a sharp, under-sampled edge (an edge-spread σ of half a pixel, as on the Photron beam) is
not band-limited, so every interpolant reads its sub-pixel motion with a phase-dependent
gain (cubic B-spline 0.95–1.06, OpenCV's bilinear Lucas–Kanade 1.10–1.12 at σ = 0.53 px);
a σ = 1 px pre-filter makes the edge band-limited enough that the spline's gain is
0.997–1.006 at every phase (tests/test_dic.py). Only windows around the subsets are
filtered — unless the caller declares, with :func:`frame_splines`, that so many subsets are
registered in a frame that filtering it whole once is the cheaper way (then every window
is the whole frame's coefficients).
The shape function maps a reference point at (Δx, Δy) from the subset centre to
(x₀ + u + (1 + u_x)Δx + u_yΔy, y₀ + v + v_xΔx + (1 + v_y)Δy); each step composes the
warp with the inverse of the increment (Baker & Matthews 2004).

References
----------
.. [1] B. Pan, K. Li and W. Tong, "Fast, robust and accurate digital image correlation
   calculation without redundant computations", Exp. Mech. 53, 1277–1289, 2013.
.. [2] B. Pan, "Bias error reduction of digital image correlation using Gaussian
   pre-filtering", Opt. Lasers Eng. 51, 1161–1167, 2013.
.. [3] S. Baker and I. Matthews, "Lucas-Kanade 20 years on: a unifying framework",
   Int. J. Comput. Vis. 56(3), 221–255, 2004.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field
from functools import lru_cache

import cv2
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
    #: σ of the Gaussian both images were smoothed by (0: none).
    prefilter_sigma_px: float = 0.0
    #: Inverse Gauss–Newton Hessians of the parameter subsets solved for so far
    #: (:meth:`inverse_for`), kept with the subset that fixes them
    _inverses: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def size(self) -> int:
        return 2 * self.half + 1

    def inverse_for(self, free: tuple[int, ...]) -> np.ndarray:
        """The inverse Gauss–Newton Hessian of the warp parameters ``free`` (indices into
        (u, u_x, u_y, v, v_x, v_y)), the others held: computed once per subset."""
        if len(free) == 6:
            return self.hessian_inv
        if free not in self._inverses:
            sd = self.steepest[:, list(free)]
            self._inverses[free] = np.linalg.pinv(sd.T @ sd, hermitian=True)
        return self._inverses[free]


def _gradient(a: np.ndarray, axis: int) -> np.ndarray:
    """Fourth-order central difference (−f₊₂ + 8f₊₁ − 8f₋₁ + f₋₂)/12 of the interior."""
    s = [slice(2, -2), slice(2, -2)]
    out = np.zeros_like(a[2:-2, 2:-2])
    for shift, w in ((2, -1.0), (1, 8.0), (-1, -8.0), (-2, 1.0)):
        idx = list(s)
        idx[axis] = slice(2 + shift, a.shape[axis] - 2 + shift)
        out += w * a[tuple(idx)]
    return out / 12.0


def _margin(sigma_px: float) -> int:
    """Pixels of context a Gaussian of σ needs (its kernel is cut at 3σ, rounded up)."""
    return int(np.ceil(3.0 * sigma_px)) if sigma_px > 0 else 0


def smoothed_crop(
    img: np.ndarray, xa: int, ya: int, xb: int, yb: int, sigma_px: float
) -> np.ndarray:
    """``img[ya:yb, xa:xb]`` as float, smoothed by a Gaussian of ``sigma_px`` (0: none)
    computed from up to 3σ of context around it (the frame's border reflected where the
    context runs out), so a window's filtered values equal the whole frame's."""
    if sigma_px <= 0:
        return np.asarray(img[ya:yb, xa:xb], float)
    h, w = img.shape
    m = _margin(sigma_px)
    xa2, ya2, xb2, yb2 = max(xa - m, 0), max(ya - m, 0), min(xb + m, w), min(yb + m, h)
    big = np.asarray(img[ya2:yb2, xa2:xb2], np.float64)
    big = cv2.GaussianBlur(big, (2 * m + 1, 2 * m + 1), sigma_px, borderType=cv2.BORDER_REFLECT)
    return big[ya - ya2 : ya - ya2 + (yb - ya), xa - xa2 : xa - xa2 + (xb - xa)]


def reference_subset(
    reference: np.ndarray, x: int, y: int, half: int, prefilter_sigma_px: float = 0.0
) -> ReferenceSubset | None:
    """The subset of ``reference`` centred on pixel (x, y), or None where it (with the two
    pixels the gradient needs) leaves the frame or holds no texture at all; smoothed by a
    Gaussian of ``prefilter_sigma_px`` first (0: none), as :func:`register` then smooths
    the frames."""
    h, w = reference.shape
    if x - half - 2 < 0 or y - half - 2 < 0 or x + half + 3 > w or y + half + 3 > h:
        return None
    big = smoothed_crop(
        reference, x - half - 2, y - half - 2, x + half + 3, y + half + 3, prefilter_sigma_px
    )
    f = big[2:-2, 2:-2]
    fx, fy = _gradient(big, 1), _gradient(big, 0)
    zero_mean = (f - f.mean()).ravel()
    norm = float(np.sqrt(zero_mean @ zero_mean))
    # blank: no variation at all (a filtered constant keeps ~1e-13 of rounding, not texture)
    if norm <= 1e-9 * (np.abs(f).max() + 1.0) * np.sqrt(f.size):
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
        float(prefilter_sigma_px),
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
    #: (u_x, u_y, v_x, v_y) of the affine warp at the solution (the next frame's start)
    gradients: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def _warp(p: np.ndarray) -> np.ndarray:
    u, ux, uy, v, vx, vy = p
    return np.array([[1 + ux, uy, u], [vx, 1 + vy, v], [0.0, 0.0, 1.0]])


class _WholeFrame:
    """One frame's cubic B-spline coefficients (after the pre-filter), computed when
    first asked for (:func:`frame_splines`)."""

    def __init__(self, image: np.ndarray, sigma_px: float) -> None:
        self.image, self.sigma_px = image, float(sigma_px)
        self._coeffs: np.ndarray | None = None

    def coefficients(self) -> np.ndarray:
        if self._coeffs is None:
            h, w = self.image.shape
            whole = smoothed_crop(self.image, 0, 0, w, h, self.sigma_px)
            self._coeffs = ndimage.spline_filter(whole, order=3, mode="mirror")
        return self._coeffs


_WHOLE_FRAME: ContextVar[_WholeFrame | None] = ContextVar("twin_whole_frame", default=None)


@contextmanager
def frame_splines(image: np.ndarray, sigma_px: float) -> Iterator[None]:
    """Within the block, every registration in ``image`` (this very array, pre-filtered by
    ``sigma_px``) samples one set of B-spline coefficients of the whole frame, computed
    once on first use, instead of fitting a window per registration step: for many
    subsets in a small frame (the Tacoma film's 83 subsets ask for ~770 windows of
    34 × 34 px a frame, ~0.26 ms each; its whole 334 × 250 frame takes 2.3 ms). Away from
    a window's edge the two agree (the spline's mirror boundary decays as 0.27 per pixel;
    6 px of margin).

    The frame must not change inside the block."""
    token = _WHOLE_FRAME.set(_WholeFrame(image, sigma_px))
    try:
        yield
    finally:
        _WHOLE_FRAME.reset(token)


def _spline_window(
    img: np.ndarray, x0: int, y0: int, size: int, sigma_px: float = 0.0
) -> tuple[np.ndarray, tuple]:
    """Cubic B-spline coefficients of the frame's window at (x0, y0) (smoothed by a
    Gaussian of ``sigma_px`` first), kept inside the frame, and the window's origin (the
    whole frame's, origin (0, 0), inside :func:`frame_splines` for this frame)."""
    whole = _WHOLE_FRAME.get()
    if whole is not None and whole.image is img and whole.sigma_px == float(sigma_px):
        return whole.coefficients(), (0, 0)
    h, w = img.shape
    # shifted (not clipped) to stay inside the frame, so it keeps its size (at most the
    # frame's)
    sx, sy = min(size, w), min(size, h)
    xa, ya = max(min(x0, w - sx), 0), max(min(y0, h - sy), 0)
    window = smoothed_crop(img, xa, ya, xa + sx, ya + sy, sigma_px)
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
            reach = max(reach, _reach(subset.half, p))
            x0, y0 = int(np.floor(cx + p[0])) - reach, int(np.floor(cy + p[3])) - reach
            new, new_origin = _spline_window(img, x0, y0, 2 * reach + 2, subset.prefilter_sigma_px)
            if new_origin == origin and new.shape == coeffs.shape:
                return Registration(np.nan, np.nan, 0.0, done, False, True)  # cannot fit
            coeffs, origin = new, new_origin
            continue
        if status == 2:
            return Registration(p[0], p[3], 0.0, done, False, False)
        if status in (3, 4):
            return Registration(np.nan, np.nan, 0.0, done, False, True)
        return Registration(
            float(p[0]), float(p[3]), float(zncc), done, status == 0, True, _gradients(p)
        )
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


def _reach(half: int, p: np.ndarray) -> int:
    """Half-width of the B-spline window a subset warped by ``p`` needs around its
    centre: the farthest corner of the warped square plus 6 px (taps and a margin to move
    in before the window must move)."""
    spread = max(abs(1 + p[1]) + abs(p[2]), abs(p[4]) + abs(1 + p[5]))
    return int(np.ceil(half * spread)) + 6


def _gradients(p: np.ndarray) -> tuple[float, float, float, float]:
    return float(p[1]), float(p[2]), float(p[4]), float(p[5])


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
    shape: str = "affine",
    start_gradients: tuple[float, float, float, float] | None = None,
) -> Registration:
    """IC-GN registration of ``subset`` in ``image`` from a displacement guess.

    Parameters
    ----------
    image : (H, W) ndarray
        The current frame.
    subset : ReferenceSubset
        From :func:`reference_subset` on the reference frame (the frame is smoothed by the
        same pre-filter, window by window).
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
    shape : {"affine", "translation"}
        First-order shape function (displacement and its four gradients) or zero-order
        (displacement only: the fallback where the affine warp runs away on a subset
        that changed too much to be matched as a deformed copy).
    start_gradients : (u_x, u_y, v_x, v_y), optional
        Starting displacement gradients of the affine warp (the last frame's solution: a
        subset that rotates or stretches steadily starts close to its next answer); zero
        by default and for ``shape="translation"``.

    Returns
    -------
    Registration
        Displacement of the centre, ZNCC, iterations, convergence.
    """
    img = np.asarray(image)  # cropped and made float per window below, never whole
    g = start_gradients if start_gradients is not None and shape == "affine" else (0, 0, 0, 0)
    p = np.array([guess_uv[0], g[0], g[1], guess_uv[1], g[2], g[3]], float)
    reach = _reach(subset.half, p)
    if shape == "translation":
        free = {"x": [0], "y": [3]}.get(only or "", [0, 3])
    else:
        free = {"x": [0, 1, 2], "y": [3, 4, 5]}.get(only or "", list(range(6)))
    h_inv = subset.inverse_for(tuple(free))
    kernels = _bspline_kernel()
    if kernels is not None:
        full = np.zeros((6, 6))
        full[np.ix_(free, free)] = h_inv
        return _register_compiled(
            img, subset, p, full, kernels[1], max_iterations, tolerance_px, reach
        )
    sd = subset.steepest[:, free]
    return _register_numpy(img, subset, p, free, sd, h_inv, max_iterations, tolerance_px, reach)


def sample_warped(
    img: np.ndarray,
    subset: ReferenceSubset,
    window: tuple,
    x: np.ndarray,
    y: np.ndarray,
    reach: int,
) -> tuple:
    """The frame's values at the warped subset's points (x, y) (frame pixels), from a
    cubic B-spline window around them, moved or grown when the points leave it; shared by
    the affine and the quadratic NumPy loops.

    ``window`` is (coefficients or None, origin). Returns ("ok", zero-mean values, their
    norm, window, reach), or ("outside",) where a point leaves the frame, ("unfit",)
    where no window holds them, ("blank",) where the values are uniform."""
    h, w = img.shape
    coeffs, origin = window
    xmin, xmax, ymin, ymax = x.min(), x.max(), y.min(), y.max()
    if xmin < 0 or ymin < 0 or xmax > w - 1 or ymax > h - 1:
        return ("outside",)
    if coeffs is None or not _fits(coeffs, origin, xmin, xmax, ymin, ymax):
        reach = max(reach, int(np.ceil(max(xmax - xmin, ymax - ymin) / 2)) + 6)
        xc, yc = int(np.floor((xmin + xmax) / 2)), int(np.floor((ymin + ymax) / 2))
        coeffs, origin = _spline_window(
            img, xc - reach, yc - reach, 2 * reach + 2, subset.prefilter_sigma_px
        )
        if not _fits(coeffs, origin, xmin, xmax, ymin, ymax):
            # so deformed that it does not fit a window, or at the frame's very edge:
            # never sample outside the coefficients
            return ("unfit",)
    g = sample_bspline(coeffs, x - origin[0], y - origin[1])
    g_zero = g - g.mean()
    g_norm = float(np.sqrt(g_zero @ g_zero))
    if g_norm == 0:
        return ("blank",)
    return "ok", g_zero, g_norm, (coeffs, origin), reach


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
    cx, cy = subset.centre
    window = (None, (0, 0))
    g_norm, g_zero = 1.0, np.zeros_like(subset.zero_mean)
    for it in range(1, max_iterations + 1):
        x = cx + p[0] + (1 + p[1]) * subset.dx + p[2] * subset.dy
        y = cy + p[3] + p[4] * subset.dx + (1 + p[5]) * subset.dy
        got = sample_warped(img, subset, window, x, y, reach)
        if got[0] == "outside":
            return Registration(p[0], p[3], 0.0, it, False, False)
        if got[0] == "unfit":
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        if got[0] == "blank":
            return Registration(p[0], p[3], 0.0, it, False, True)
        _, g_zero, g_norm, window, reach = got
        residual = subset.zero_mean - (subset.norm / g_norm) * g_zero
        dp = np.zeros(6)
        dp[free] = -h_inv @ (sd.T @ residual)
        p = _params(_warp(p) @ _inverse_affine(_warp(dp)))
        if not np.isfinite(p).all():  # a degenerate step (the warp collapsed): no match
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        step = abs(dp[0]) + abs(dp[3]) + subset.half * (np.abs(dp[[1, 2, 4, 5]]).sum())
        if step < tolerance_px:
            zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
            return Registration(float(p[0]), float(p[3]), zncc, it, True, True, _gradients(p))
    zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
    return Registration(float(p[0]), float(p[3]), zncc, max_iterations, False, True)
