"""Second-order (quadratic) shape function for IC-GN subset registration.

The affine subset of :mod:`twin.tracking.icgn` assumes the displacement varies linearly
across the subset; where it curves within one subset (a deformation wavelength of a few
subset sizes) the affine fit averages the curve away and reads a smaller amplitude. The
second-order shape function adds the six second derivatives: a reference point at
(Δx, Δy) from the centre goes to

    x′ = Δx + u + u_x Δx + u_y Δy + ½u_xx Δx² + u_xy ΔxΔy + ½u_yy Δy²
    y′ = Δy + v + v_x Δx + v_y Δy + ½v_xx Δx² + v_xy ΔxΔy + ½v_yy Δy²

(12 parameters). The inverse-compositional update needs the warp as a matrix: it acts on
ξ = (Δx², ΔxΔy, Δy², Δx, Δy, 1) as a 6 × 6 matrix whose first three rows hold the
products x′², x′y′, y′² truncated to second order (Gao et al. 2015); each step composes
the warp with the inverse of the increment's matrix, exactly as the affine 3 × 3 case.
The loop samples the same cubic B-spline window of the frame as the affine registration.

References
----------
.. [1] Y. Gao, T. Cheng, Y. Su, X. Xu, Y. Zhang and Q. Zhang, "High-efficiency and
   high-accuracy digital image correlation for three-dimensional measurement", Opt.
   Lasers Eng. 65, 73–80, 2015.
.. [2] H. Lu and P. D. Cary, "Deformation measurements by digital image correlation:
   implementation of a second-order displacement gradient", Exp. Mech. 40, 393–400, 2000.
"""

from __future__ import annotations

import numpy as np

from twin.tracking.icgn import ReferenceSubset, Registration, sample_warped

#: Parameter order: u, u_x, u_y, u_xx, u_xy, u_yy, v, v_x, v_y, v_xx, v_xy, v_yy.
N_PARAMS = 12


def warp_matrix(p: np.ndarray) -> np.ndarray:
    """The 6 × 6 matrix of the quadratic warp ``p`` acting on ξ = (Δx², ΔxΔy, Δy², Δx,
    Δy, 1), the product rows truncated to second order (Gao et al. 2015)."""
    u, ux, uy, uxx, uxy, uyy, v, vx, vy, vxx, vxy, vyy = p
    a, b, c, d = 1 + ux, uy, vx, 1 + vy
    return np.array(
        [
            [a * a + u * uxx, 2 * (a * b + u * uxy), b * b + u * uyy, 2 * u * a, 2 * u * b, u * u],
            [
                a * c + 0.5 * (u * vxx + v * uxx),
                a * d + b * c + u * vxy + v * uxy,
                b * d + 0.5 * (u * vyy + v * uyy),
                u * c + v * a,
                u * d + v * b,
                u * v,
            ],
            [c * c + v * vxx, 2 * (c * d + v * vxy), d * d + v * vyy, 2 * v * c, 2 * v * d, v * v],
            [0.5 * uxx, uxy, 0.5 * uyy, a, b, u],
            [0.5 * vxx, vxy, 0.5 * vyy, c, d, v],
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        ]
    )


def warp_params(m: np.ndarray) -> np.ndarray:
    """The 12 parameters of a warp matrix (its x′ and y′ rows)."""
    x, y = m[3], m[4]
    u_part = [x[5], x[3] - 1, x[4], 2 * x[0], x[1], 2 * x[2]]
    v_part = [y[5], y[3], y[4] - 1, 2 * y[0], y[1], 2 * y[2]]
    return np.array(u_part + v_part)


def warp_points(p: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the warp ``p`` sends reference offsets (dx, dy) (offsets from the centre)."""
    u, ux, uy, uxx, uxy, uyy, v, vx, vy, vxx, vxy, vyy = p
    q = (0.5 * dx * dx, dx * dy, 0.5 * dy * dy)
    x = dx + u + ux * dx + uy * dy + uxx * q[0] + uxy * q[1] + uyy * q[2]
    y = dy + v + vx * dx + vy * dy + vxx * q[0] + vxy * q[1] + vyy * q[2]
    return x, y


def quadratic_steepest(subset: ReferenceSubset) -> np.ndarray:
    """(N, 12) steepest-descent images ∇f · ∂W/∂p of the reference subset at p = 0."""
    gx, gy = subset.steepest[:, 0], subset.steepest[:, 3]
    dx, dy = subset.dx, subset.dy
    basis = np.stack([np.ones_like(dx), dx, dy, 0.5 * dx * dx, dx * dy, 0.5 * dy * dy], axis=1)
    return np.concatenate([gx[:, None] * basis, gy[:, None] * basis], axis=1)


def register_quadratic(
    image: np.ndarray,
    subset: ReferenceSubset,
    guess_uv: tuple[float, float],
    *,
    max_iterations: int = 40,
    tolerance_px: float = 1e-3,
    only: str | None = None,
    start_gradients: tuple[float, float, float, float] | None = None,
) -> Registration:
    """IC-GN registration of ``subset`` in ``image`` with the second-order shape
    function (the module's description); the arguments and the result as
    :func:`twin.tracking.icgn.register` (``gradients``: the warp's first-order part).

    ``only="x"`` or ``"y"`` solves the six parameters of that axis, the other axis kept
    at the guess (an edge)."""
    img = np.asarray(image)
    cx, cy = subset.centre
    g = start_gradients or (0.0, 0.0, 0.0, 0.0)
    p = np.zeros(N_PARAMS)
    p[[0, 1, 2, 6, 7, 8]] = guess_uv[0], g[0], g[1], guess_uv[1], g[2], g[3]
    free = {"x": list(range(6)), "y": list(range(6, 12))}.get(only or "", list(range(12)))
    sd = quadratic_steepest(subset)[:, free]
    h_inv = np.linalg.pinv(sd.T @ sd, hermitian=True)
    window, reach = (None, (0, 0)), subset.half + 6
    g_zero, g_norm = np.zeros_like(subset.zero_mean), 1.0
    for it in range(1, max_iterations + 1):
        wx, wy = warp_points(p, subset.dx, subset.dy)
        got = sample_warped(img, subset, window, cx + wx, cy + wy, reach)
        if got[0] == "outside":
            return Registration(p[0], p[6], 0.0, it, False, False)
        if got[0] == "unfit":
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        if got[0] == "blank":
            return Registration(p[0], p[6], 0.0, it, False, True)
        _, g_zero, g_norm, window, reach = got
        residual = subset.zero_mean - (subset.norm / g_norm) * g_zero
        dp = np.zeros(N_PARAMS)
        dp[free] = -h_inv @ (sd.T @ residual)
        try:
            p = warp_params(warp_matrix(p) @ np.linalg.inv(warp_matrix(dp)))
        except np.linalg.LinAlgError:
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        if not np.isfinite(p).all():
            return Registration(np.nan, np.nan, 0.0, it, False, True)
        sx, sy = warp_points(dp, subset.dx, subset.dy)
        if np.max(np.abs(sx - subset.dx) + np.abs(sy - subset.dy)) < tolerance_px:
            zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
            return Registration(float(p[0]), float(p[6]), zncc, it, True, True, _first_order(p))
    zncc = float(subset.zero_mean @ g_zero / (subset.norm * g_norm))
    return Registration(float(p[0]), float(p[6]), zncc, max_iterations, False, True)


def _first_order(p: np.ndarray) -> tuple[float, float, float, float]:
    return float(p[1]), float(p[2]), float(p[7]), float(p[8])
