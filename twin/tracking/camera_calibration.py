"""Camera calibration from checkerboard frames (OpenCV's ``calibrateCamera``), and the camera
file that ``twin track --camera`` reads to undistort tracked positions.

The board's inner corners are found in every frame (``findChessboardCorners``, refined to
sub-pixel by ``cornerSubPix``), paired with the board's own grid (square size in metres),
and the pinhole intrinsics (f_x, f_y, c_x, c_y) with Brown–Conrady distortion (k1, k2, p1,
p2, k3; :mod:`twin.optics.distortion`) are fitted by Zhang's method. The camera file is JSON:

    {"image_size_px": [W, H], "focal_px": [f_x, f_y], "principal_point_px": [c_x, c_y],
     "distortion": {"k1": …, "k2": …, "p1": …, "p2": …, "k3": …},
     "rms_reprojection_px": …, "views": N}
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.fileio import atomic_text, read_json
from twin.optics.distortion import BrownConrady, undistort_px
from twin.tracking.tracks import Tracks

#: Largest |coefficient| a camera file may hold (a lens beyond it folds its own image).
MAX_COEFFICIENT = 100.0


@dataclass(frozen=True)
class CameraCalibration:
    """A camera's intrinsics and lens distortion, in pixels of its full frame."""

    image_size_px: tuple[int, int]
    focal_px: tuple[float, float]
    principal_point_px: tuple[float, float]
    distortion: BrownConrady
    rms_reprojection_px: float | None = None
    views: int | None = None

    def undistort(self, uv_px: np.ndarray) -> np.ndarray:
        """Tracked (distorted) pixel positions (..., 2) → where an ideal pinhole camera
        with the same intrinsics would see them (NaN stays NaN)."""
        return undistort_px(uv_px, self.distortion, self.focal_px, self.principal_point_px)

    def as_dict(self) -> dict:
        d = self.distortion
        return {
            "image_size_px": list(self.image_size_px),
            "focal_px": list(self.focal_px),
            "principal_point_px": list(self.principal_point_px),
            "distortion": {"k1": d.k1, "k2": d.k2, "p1": d.p1, "p2": d.p2, "k3": d.k3},
            "rms_reprojection_px": self.rms_reprojection_px,
            "views": self.views,
        }


def save_camera(cal: CameraCalibration, path: str | os.PathLike[str]) -> None:
    """Write a camera file (atomically)."""
    atomic_text(Path(path), json.dumps(cal.as_dict(), indent=2) + "\n")


def _pair(data: dict, key: str, path: Path, *, positive: bool) -> tuple[float, float]:
    v = data.get(key)
    if not (isinstance(v, list) and len(v) == 2):
        raise TwinError(f"{path}: {key}: expected two numbers, got {v!r}")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise TwinError(f"{path}: {key}: {x!r} is not a finite number")
        if positive and x <= 0:
            raise TwinError(f"{path}: {key}: {x!r} must be > 0")
        out.append(float(x))
    return out[0], out[1]


def load_camera(path: str | os.PathLike[str]) -> CameraCalibration:
    """Read a camera file written by ``twin camera calibrate`` (strict: a missing or
    malformed field is one line naming the file and the field)."""
    path = Path(path)
    data = read_json(path, "camera file")
    if not isinstance(data, dict):
        raise TwinError(f"{path}: expected a JSON object (a camera file)")
    known = {
        "image_size_px",
        "focal_px",
        "principal_point_px",
        "distortion",
        "rms_reprojection_px",
        "views",
    }
    extra = sorted(set(data) - known)
    if extra:
        raise TwinError(f"{path}: {extra[0]}: not a camera-file field")
    size = _pair(data, "image_size_px", path, positive=True)
    if any(s != int(s) for s in size):
        raise TwinError(f"{path}: image_size_px: expected whole pixels, got {list(size)}")
    focal = _pair(data, "focal_px", path, positive=True)
    centre = _pair(data, "principal_point_px", path, positive=False)
    dist = data.get("distortion")
    if not isinstance(dist, dict):
        raise TwinError(f"{path}: distortion: expected a table of k1, k2, p1, p2, k3")
    coeffs = {}
    for k in ("k1", "k2", "p1", "p2", "k3"):
        x = dist.get(k, 0.0)
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise TwinError(f"{path}: distortion.{k}: {x!r} is not a finite number")
        if abs(x) > MAX_COEFFICIENT:
            raise TwinError(f"{path}: distortion.{k}: {x} is beyond ±{MAX_COEFFICIENT:g}")
        coeffs[k] = float(x)
    bad = sorted(set(dist) - set(coeffs))
    if bad:
        raise TwinError(f"{path}: distortion.{bad[0]}: not a Brown–Conrady coefficient")
    return CameraCalibration(
        (int(size[0]), int(size[1])),
        focal,
        centre,
        BrownConrady(**coeffs),
        data.get("rms_reprojection_px"),
        data.get("views"),
    )


def board_corners(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 2) of a checkerboard of ``pattern`` (columns, rows of
    inner corners) in an 8-bit grey image, or None where the board is not found."""
    import cv2

    grey = np.asarray(image)
    if grey.dtype != np.uint8:
        top = float(grey.max()) or 1.0
        grey = np.clip(grey / top * 255.0, 0, 255).astype(np.uint8)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(grey, pattern, flags=flags)
    if not found:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    refined = cv2.cornerSubPix(grey, corners, (11, 11), (-1, -1), criteria)
    return refined.reshape(-1, 2).astype(np.float64)


def calibrate(
    frames: Iterable[tuple[int, np.ndarray]],
    pattern: tuple[int, int],
    square_m: float,
    *,
    radial_terms: int = 3,
) -> tuple[CameraCalibration, list[int]]:
    """Fit intrinsics and distortion to checkerboard frames.

    Parameters
    ----------
    frames : iterable of (index, image)
        Grey frames, all the same size (read one at a time: only their corners are kept).
    pattern : (int, int)
        Inner corners per row and per column of the board.
    square_m : float
        Side of one square.
    radial_terms : {2, 3}
        Radial coefficients fitted: k1, k2 (k3 held at 0: a long or moderate lens, whose
        views cannot tell k3 from k2) or k1, k2, k3.

    Returns
    -------
    (CameraCalibration, list of int)
        The calibration and the indices of the frames the board was not found in.
    """
    import cv2

    cols, rows = pattern
    grid = np.zeros((cols * rows, 3), np.float32)
    grid[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    objects, images, missed = [], [], []
    shape = None
    for k, img in frames:
        shape = img.shape[:2] if shape is None else shape
        if img.shape[:2] != shape:
            raise TwinError(
                f"frame {k}: {img.shape[1]}x{img.shape[0]} px, not {shape[1]}x{shape[0]} "
                "like the first"
            )
        corners = board_corners(img, pattern)
        if corners is None:
            missed.append(k)
            continue
        objects.append(grid)
        images.append(corners.astype(np.float32).reshape(-1, 1, 2))
    if len(images) < 3:
        raise TwinError(
            f"the {cols}x{rows} board was found in {len(images)} of "
            f"{len(images) + len(missed)} frames: "
            "calibration needs at least 3 views (check --board: inner corners per row x column)"
        )
    if radial_terms not in (2, 3):
        raise TwinError(f"--radial-terms: {radial_terms} is not 2 or 3")
    flags = cv2.CALIB_FIX_K3 if radial_terms == 2 else 0
    rms, k, dist, _, _ = cv2.calibrateCamera(
        objects, images, (shape[1], shape[0]), None, None, flags=flags
    )
    d = dist.ravel()
    cal = CameraCalibration(
        image_size_px=(int(shape[1]), int(shape[0])),
        focal_px=(float(k[0, 0]), float(k[1, 1])),
        principal_point_px=(float(k[0, 2]), float(k[1, 2])),
        distortion=BrownConrady(
            k1=float(d[0]), k2=float(d[1]), p1=float(d[2]), p2=float(d[3]), k3=float(d[4])
        ),
        rms_reprojection_px=float(rms),
        views=len(images),
    )
    return cal, missed


def undistort_tracks(
    tracks: Tracks, cal: CameraCalibration, frame_shape: tuple[int, int], offset_px=(0, 0)
) -> Tracks:
    """Tracks with every position undistorted by the camera file (``offset_px``: the
    frames' top-left pixel on the full sensor, for a sensor ROI crop).

    Raises TwinError where the camera file was made for another image size than the
    frames' full sensor (``frame_shape``, (rows, columns) of the full image)."""
    from dataclasses import replace

    h, w = frame_shape
    if tuple(cal.image_size_px) != (w, h):
        raise TwinError(
            f"--camera: calibrated on {cal.image_size_px[0]}x{cal.image_size_px[1]} px "
            f"images, the frames are {w}x{h} px (the same camera at the same resolution)"
        )
    uv = np.stack([tracks.x_px + offset_px[0], tracks.y_px + offset_px[1]], axis=-1)
    flat = cal.undistort(uv)
    return replace(tracks, x_px=flat[..., 0] - offset_px[0], y_px=flat[..., 1] - offset_px[1])
