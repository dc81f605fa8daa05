"""A checkerboard seen by a distorting camera, drawn here supersampled (independent of OpenCV:
every pixel's sub-samples undistorted by Newton's method, cast onto the board's plane and
coloured by the square they land in)."""

from __future__ import annotations

import numpy as np

from twin.optics.distortion import BrownConrady, undistort_normalised


def rotation(rx: float, ry: float, rz: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    a = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    b = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    c = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return c @ b @ a


def rays(shape, focal_px, principal_px, d: BrownConrady, n: int = 3) -> np.ndarray:
    """(H, W, n², 2) ideal normalised coordinates of every pixel's n × n sub-samples."""
    h, w = shape
    o = (np.arange(n) + 0.5) / n - 0.5
    u = np.arange(w)[None, :, None, None] + o[None, None, None, :]
    v = np.arange(h)[:, None, None, None] + o[None, None, :, None]
    u, v = np.broadcast_arrays(u, v)
    xy = np.stack([(u - principal_px[0]) / focal_px, (v - principal_px[1]) / focal_px], -1)
    return undistort_normalised(xy.reshape(h, w, n * n, 2), d)


def board_image(
    ideal: np.ndarray, r: np.ndarray, t: np.ndarray, squares: tuple[int, int], square_m: float
) -> np.ndarray:
    """8-bit image of a board (``squares`` columns × rows, a white margin of one square) at
    pose x_c = r·x_b + t, from the sub-sample rays ``ideal`` of :func:`rays`."""
    d = np.concatenate([ideal, np.ones((*ideal.shape[:-1], 1))], axis=-1)  # ray directions
    normal, origin = r[:, 2], t
    s = (origin @ normal) / (d @ normal)
    pts = d * s[..., None] - origin
    bx, by = pts @ r[:, 0], pts @ r[:, 1]
    i, j = np.floor(bx / square_m), np.floor(by / square_m)
    cols, rows = squares
    on = (i >= 0) & (i < cols) & (j >= 0) & (j < rows)
    margin = (i >= -1) & (i <= cols) & (j >= -1) & (j <= rows)
    value = np.where(on, np.where((i + j) % 2 == 0, 0.08, 0.92), np.where(margin, 0.92, 0.5))
    value = np.where(s > 0, value, 0.5)
    return np.clip(np.rint(value.mean(axis=-1) * 255), 0, 255).astype(np.uint8)
