"""A real picture moved by a known rigid motion: ground truth for a tracker on real
texture (the Tacoma film's own frame rolled and panned, ``experiments/
tacoma_known_motion.py``). The picture is enlarged by Lanczos interpolation, rotated and
shifted there (Lanczos again), area-averaged back to its pixels and given sensor noise —
no step shares the tracker's cubic B-spline, so the check is no inverse crime."""

from __future__ import annotations

import cv2
import numpy as np

from twin.errors import TwinError


def roll_and_pan(
    image: np.ndarray,
    roll_rad: np.ndarray,
    shift_px: np.ndarray,
    centre_px: tuple[float, float],
    *,
    upsample: int = 4,
    noise_dn: float = 1.0,
    seed: int = 0,
) -> list[np.ndarray]:
    """Frames of ``image`` rotated by ``roll_rad[k]`` about ``centre_px`` and then shifted
    by ``shift_px[k]`` = (dx, dy): frame k shows at x′ = R(θ_k)(x − c) + c + s_k what the
    picture shows at x. Outside the picture is black.

    Parameters
    ----------
    image : (H, W) ndarray
        The picture (8 bit).
    roll_rad : (T,) ndarray
        Rotation per frame, rad (positive: clockwise on screen, y down).
    shift_px : (T, 2) ndarray
        Shift per frame, px.
    centre_px : (float, float)
        The rotation's centre (x, y), px.
    upsample : int
        The enlargement the motion is applied at.
    noise_dn : float
        σ of the Gaussian noise added to each frame, DN.
    seed : int
        Noise seed.

    Returns
    -------
    list of (H, W) uint8 ndarray
    """
    roll = np.asarray(roll_rad, float)
    shift = np.asarray(shift_px, float).reshape(-1, 2)
    if len(roll) != len(shift):
        raise TwinError(f"roll_and_pan: {len(roll)} rolls but {len(shift)} shifts")
    img = np.asarray(image, np.float32)
    if img.ndim != 2 or upsample < 1:
        raise TwinError(
            f"roll_and_pan: a grey (H, W) picture and upsample >= 1 are needed "
            f"(got shape {img.shape}, upsample {upsample})"
        )
    h, w = img.shape
    big = cv2.resize(img, (w * upsample, h * upsample), interpolation=cv2.INTER_LANCZOS4)
    half = (upsample - 1) / 2  # pixel x sits at upsample·x + half on the enlarged grid
    rng = np.random.default_rng(seed)
    frames = []
    for theta, s in zip(roll, shift, strict=True):
        r, t = _affine(theta, s, centre_px)
        tb = upsample * t + half * (np.eye(2) - r) @ np.ones(2)
        m = np.hstack([r, tb[:, None]])
        moved = cv2.warpAffine(
            big, m, (w * upsample, h * upsample), flags=cv2.INTER_LANCZOS4,
            borderMode=cv2.BORDER_CONSTANT,
        )  # fmt: skip
        frame = cv2.resize(moved, (w, h), interpolation=cv2.INTER_AREA)
        frame = frame + rng.normal(0.0, noise_dn, frame.shape)
        frames.append(np.clip(np.round(frame), 0, 255).astype(np.uint8))
    return frames


def _affine(theta: float, shift, centre) -> tuple[np.ndarray, np.ndarray]:
    c = np.asarray(centre, float)
    r = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return r, c - r @ c + np.asarray(shift, float)


def true_positions(
    points_px: np.ndarray,
    roll_rad: np.ndarray,
    shift_px: np.ndarray,
    centre_px: tuple[float, float],
) -> np.ndarray:
    """Where the material at ``points_px`` ((N, 2), its place in frame 0 of
    :func:`roll_and_pan`) lies in every frame: (T, N, 2)."""
    pts = np.asarray(points_px, float).reshape(-1, 2)
    r0, t0 = _affine(roll_rad[0], shift_px[0], centre_px)
    material = np.linalg.solve(r0, (pts - t0).T).T  # its place in the picture
    shifts = np.asarray(shift_px, float).reshape(-1, 2)
    out = []
    for theta, s in zip(np.asarray(roll_rad, float), shifts, strict=True):
        r, t = _affine(theta, s, centre_px)
        out.append(material @ r.T + t)
    return np.array(out)


def stays_inside(truth: np.ndarray, box: tuple[int, int, int, int], half_px: int) -> np.ndarray:
    """(N,) whether each point's (2·half_px + 1)² subset stays inside ``box`` = (row0,
    row1, col0, col1) — the picture inside the frame's black borders
    (:func:`twin.tracking.borders.picture_box`) — at its true positions ``truth`` (T, N, 2)
    in every frame."""
    r0, r1, c0, c1 = box
    x, y = truth[..., 0], truth[..., 1]
    inside = (x.min(axis=0) > c0 + half_px) & (x.max(axis=0) < c1 - half_px - 1)
    return inside & (y.min(axis=0) > r0 + half_px) & (y.max(axis=0) < r1 - half_px - 1)
