"""Compiled (Numba) cubic B-spline sampling and IC-GN steps for :mod:`twin.tracking.icgn`.

Imported only when first needed (``icgn._bspline_kernel``); the functions compile on
their first call and are cached on disk. Callers guarantee that every sample point has the
4 × 4 coefficients its spline needs (bounds checks are off).
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = {"cache": True, "fastmath": False, "boundscheck": False}


@numba.njit(**_JIT)
def weights(t):  # pragma: no cover - compiled
    """The four cubic B-spline weights at fractional offset t ∈ [0, 1)."""
    t2 = t * t
    t3 = t2 * t
    u = 1.0 - t
    return (
        u * u * u / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    )


@numba.njit(**_JIT)
def value(coeffs, x, y):  # pragma: no cover - compiled
    """The spline at (x, y) (window coordinates)."""
    ix = int(np.floor(x))
    iy = int(np.floor(y))
    x0, x1, x2, x3 = weights(x - ix)
    y0, y1, y2, y3 = weights(y - iy)
    g = 0.0
    for j, wy in ((0, y0), (1, y1), (2, y2), (3, y3)):
        r = coeffs[iy - 1 + j]
        g += wy * (x0 * r[ix - 1] + x1 * r[ix] + x2 * r[ix + 1] + x3 * r[ix + 2])
    return g


@numba.njit(**_JIT)
def sample(coeffs, xs, ys):  # pragma: no cover - compiled
    """The spline at every (xs[k], ys[k])."""
    out = np.empty(xs.shape[0])
    for k in range(xs.shape[0]):
        out[k] = value(coeffs, xs[k], ys[k])
    return out


@numba.njit(**_JIT)
def warped_sums(coeffs, ox, oy, cx, cy, p, dx, dy, f0, sd, sdg):  # pragma: no cover
    """Σg, Σg², Σ (f − f̄)·g over the subset warped by p; Σ SD·g into ``sdg``."""
    sg, sg2, f0g = 0.0, 0.0, 0.0
    sdg[:] = 0.0
    for k in range(dx.shape[0]):
        x = cx + p[0] + (1.0 + p[1]) * dx[k] + p[2] * dy[k] - ox
        y = cy + p[3] + p[4] * dx[k] + (1.0 + p[5]) * dy[k] - oy
        g = value(coeffs, x, y)
        sg += g
        sg2 += g * g
        f0g += f0[k] * g
        for m in range(6):
            sdg[m] += sd[k, m] * g
    return sg, sg2, f0g


@numba.njit(**_JIT)
def compose_inverse(p, dp):  # pragma: no cover - compiled
    """p ← W(p) ∘ W(dp)⁻¹ in place; False when W(dp) is singular."""
    a, b, c, d = 1.0 + dp[1], dp[2], dp[4], 1.0 + dp[5]
    det = a * d - b * c
    if det == 0.0:
        return False
    ia, ib, ic, id_ = d / det, -b / det, -c / det, a / det
    tx = -(ia * dp[0] + ib * dp[3])
    ty = -(ic * dp[0] + id_ * dp[3])
    pa, pb, pc, pd = 1.0 + p[1], p[2], p[4], 1.0 + p[5]
    nu = pa * tx + pb * ty + p[0]
    nv = pc * tx + pd * ty + p[3]
    na, nb = pa * ia + pb * ic, pa * ib + pb * id_
    nc, nd = pc * ia + pd * ic, pc * ib + pd * id_
    p[0], p[1], p[2], p[3], p[4], p[5] = nu, na - 1.0, nb, nv, nc, nd - 1.0
    return True


@numba.njit(**_JIT)
def steps(
    coeffs,
    ox,
    oy,
    cx,
    cy,
    p,
    dx,
    dy,
    f0,
    fnorm,
    sd,
    sd_f0,
    sd_one,
    h_inv,
    max_steps,
    tol,
    half,
    w,
    h,
):  # pragma: no cover - compiled
    """IC-GN steps on p (in place) until converged (0), the window must move (1), the
    subset leaves the frame (2), the warped subset is flat (3), the warp degenerates (4) or
    the steps run out (5); returns (status, steps taken, ZNCC)."""
    n = dx.shape[0]
    zncc = 0.0
    sdg = np.zeros(6)
    dp = np.zeros(6)
    for it in range(max_steps):
        xmin, xmax, ymin, ymax = 1e300, -1e300, 1e300, -1e300
        for sx in (-half, half):
            for sy in (-half, half):
                xq = cx + p[0] + (1.0 + p[1]) * sx + p[2] * sy
                yq = cy + p[3] + p[4] * sx + (1.0 + p[5]) * sy
                xmin, xmax = min(xmin, xq), max(xmax, xq)
                ymin, ymax = min(ymin, yq), max(ymax, yq)
        if not (xmin >= 0 and ymin >= 0 and xmax <= w - 1 and ymax <= h - 1):
            return 2, it, zncc
        inside = xmin - ox >= 1 and ymin - oy >= 1
        if not (inside and xmax - ox < coeffs.shape[1] - 2 and ymax - oy < coeffs.shape[0] - 2):
            return 1, it, zncc
        sg, sg2, f0g = warped_sums(coeffs, ox, oy, cx, cy, p, dx, dy, f0, sd, sdg)
        gm = sg / n
        gn = np.sqrt(max(sg2 - n * gm * gm, 0.0))
        if gn == 0.0:
            return 3, it + 1, 0.0
        zncc = f0g / (fnorm * gn)
        for m in range(6):
            acc = 0.0
            for q in range(6):
                acc += h_inv[m, q] * (sd_f0[q] - (fnorm / gn) * (sdg[q] - gm * sd_one[q]))
            dp[m] = -acc
        if not compose_inverse(p, dp):
            return 4, it + 1, zncc
        for m in range(6):
            if not np.isfinite(p[m]):
                return 4, it + 1, zncc
        step = abs(dp[0]) + abs(dp[3]) + half * (abs(dp[1]) + abs(dp[2]) + abs(dp[4]) + abs(dp[5]))
        if step < tol:
            return 0, it + 1, zncc
    return 5, max_steps, zncc
