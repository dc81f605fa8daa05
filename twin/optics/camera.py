"""Projection of world points to pixel coordinates — the one place the conventions live.

World frame (right-handed, metres): x lateral (across the bridge; +x is to the left for a
viewer at the camera looking down the bridge), y vertical (up), z along the bridge axis,
away from the camera.

Camera frame: origin at the lens centre, z_c along the optical axis (towards the scene),
x_c to the image right, y_c to the image bottom (OpenCV's convention), built from the
scene's ``position_m``, ``look_at_m`` and ``up``.

Image: (u, v) = (column, row) in pixels of the *full sensor*, origin at the centre of the
top-left pixel, so the optical axis meets the sensor at ((W − 1)/2, (H − 1)/2). The image
is the upright (virtual) image, as camera software shows it. Coordinates in a region of
interest are (u − u₀, v − v₀) with (u₀, v₀) the ROI's top-left pixel.

The projection is a pinhole with image distance ``image_distance_m``: the lens focal
length f for the thesis's model, or v = fD/(D − f) for a Gaussian thin lens focused at D —
followed, where the lens has one, by its Brown–Conrady distortion
(:mod:`twin.optics.distortion`) about the principal point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from twin.optics.distortion import BrownConrady, distort_normalised, distortion_jacobian


def look_at_rotation(position_m: ArrayLike, look_at_m: ArrayLike, up: ArrayLike) -> np.ndarray:
    """World→camera rotation whose rows are the camera axes x_c, y_c, z_c in world terms."""
    c = np.asarray(position_m, dtype=float)
    z = np.asarray(look_at_m, dtype=float) - c
    nz = np.linalg.norm(z)
    if nz == 0:
        raise ValueError("look_at_m coincides with the camera position")
    z /= nz
    u = np.asarray(up, dtype=float)
    x = np.cross(u, z)  # image right = up × forward in a right-handed world with y up
    nx = np.linalg.norm(x)
    if nx < 1e-12:
        raise ValueError("the up vector is parallel to the viewing direction")
    x = -x / nx
    y = np.cross(z, x)
    return np.stack([x, y, z])


@dataclass(frozen=True)
class CameraModel:
    """A calibrated pinhole view of the world.

    Parameters
    ----------
    position_m : (3,) tuple
        Lens centre in world coordinates.
    rotation : (3, 3) ndarray
        World→camera rotation (rows x_c, y_c, z_c).
    image_distance_m : float
        Lens-to-sensor distance used for the scale (f, or v for a thin lens).
    pixel_pitch_m : float
        Pixel size (square pixels).
    resolution_px : (2,) tuple
        Full sensor width W and height H in pixels.
    distortion : BrownConrady, optional
        The lens's distortion of the pinhole image (None: none).
    """

    position_m: tuple[float, float, float]
    rotation: np.ndarray
    image_distance_m: float
    pixel_pitch_m: float
    resolution_px: tuple[int, int]
    distortion: BrownConrady | None = None

    @property
    def distorted(self) -> bool:
        """Whether the lens distorts the pinhole image."""
        return self.distortion is not None and not self.distortion.is_identity

    def pinhole(self) -> CameraModel:
        """The same camera without its distortion (what undistorted positions are in)."""
        return CameraModel(
            self.position_m,
            self.rotation,
            self.image_distance_m,
            self.pixel_pitch_m,
            self.resolution_px,
        )

    @property
    def principal_point_px(self) -> tuple[float, float]:
        w, h = self.resolution_px
        return (w - 1) / 2.0, (h - 1) / 2.0

    @property
    def focal_px(self) -> float:
        """Image distance in pixels."""
        return self.image_distance_m / self.pixel_pitch_m

    def to_camera(self, points_m: ArrayLike) -> np.ndarray:
        """World points → camera-frame coordinates (x_c, y_c, z_c)."""
        p = np.asarray(points_m, dtype=float) - np.asarray(self.position_m, dtype=float)
        return p @ self.rotation.T

    def project(self, points_m: ArrayLike) -> np.ndarray:
        """Pixel coordinates (u, v) of world points; NaN for points not in front of the lens."""
        pc = self.to_camera(points_m)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(z > 0, self.focal_px / z, np.nan)
        cx, cy = self.principal_point_px
        if not self.distorted:
            return np.stack([cx + k * pc[..., 0], cy + k * pc[..., 1]], axis=-1)
        xy = distort_normalised(
            np.stack([k * pc[..., 0], k * pc[..., 1]], -1) / self.focal_px, self.distortion
        )
        return np.stack([cx + self.focal_px * xy[..., 0], cy + self.focal_px * xy[..., 1]], -1)

    def jacobian(self, points_m: ArrayLike) -> np.ndarray:
        """∂(u, v)/∂(x, y, z) in pixels per metre, shape (..., 2, 3) (the distortion's own
        Jacobian at the point included)."""
        j = self._pinhole_jacobian(points_m)
        if not self.distorted:
            return j
        pc = self.to_camera(points_m)
        xy = pc[..., :2] / pc[..., 2:3]
        return distortion_jacobian(xy, self.distortion) @ j

    def _pinhole_jacobian(self, points_m: ArrayLike) -> np.ndarray:
        pc = self.to_camera(points_m)
        x, y, z = pc[..., 0], pc[..., 1], pc[..., 2]
        fp = self.focal_px
        zeros = np.zeros_like(z)
        jc = np.stack(
            [
                np.stack([fp / z, zeros, -fp * x / z**2], axis=-1),
                np.stack([zeros, fp / z, -fp * y / z**2], axis=-1),
            ],
            axis=-2,
        )
        return jc @ self.rotation

    def scaling_factor(self, points_m: ArrayLike, axis: ArrayLike) -> np.ndarray:
        """Exact metres per pixel for small motion along ``axis`` at each point.

        1 / |J â|, J the projection Jacobian: the true scaling factor of this camera,
        against which Eqs. (2.6)–(2.8) can be judged.
        """
        a = np.asarray(axis, dtype=float)
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        img = self.jacobian(points_m) @ a[..., None]
        return 1.0 / np.linalg.norm(img[..., 0], axis=-1)
