"""Virtual measurements: render a marker at known positions, read it out, track it.

The building block of the jig calibration, the accuracy map and the threshold study:
every number it returns has a known true value.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import cv2
import numpy as np

from twin.optics.view import camera_model
from twin.render.appearance import centered_crop, render_crop, virtual_position
from twin.render.mitsuba_scene import CropSpec
from twin.render.seeds import HAZE, VIRTUAL, derived_seed
from twin.render.sensor_model import SensorResponse
from twin.scene.models import Marker, Scene
from twin.tracking.centroid import binary_moments, weighted_centroid


@dataclass(frozen=True)
class VirtualTrack:
    """Tracked and true image positions (full-sensor px) of one marker at N positions."""

    tracked_px: np.ndarray  # (N, 2) binarised-moment centroid
    weighted_px: np.ndarray  # (N, 2) intensity-weighted centroid
    true_px: np.ndarray  # (N, 2) projection of the marker centre
    diameter_px: np.ndarray  # (N,) Eq. (3.8)
    peak_dn: np.ndarray  # (N,)


def _measure(
    frame: np.ndarray, threshold_dn: float, dark_level_dn: float, crop: CropSpec
) -> tuple[float, ...]:
    """Binarised and weighted centroids (sensor px), diameter and peak of one frame."""
    mom = binary_moments(frame[None], threshold_dn)
    bx, by = mom.centroid
    wx, wy = weighted_centroid(frame[None].astype(float), dark_level_dn + 0.5)
    return (
        bx[0] + crop.u0,
        by[0] + crop.v0,
        wx[0] + crop.u0,
        wy[0] + crop.v0,
        mom.equivalent_diameter[0],
        frame.max(),
    )


def measure_positions(
    mi: ModuleType,
    scene: Scene,
    marker: Marker,
    displacements_m: np.ndarray,
    *,
    spp: int = 64,
    threshold_dn: float = 10.0,
    seed: int = 0,
    full: bool = False,
    crop_px: int | None = None,
) -> VirtualTrack:
    """Render a marker displaced by known amounts, expose it with the sensor model and track
    it: the measured positions for a known motion.

    Parameters
    ----------
    mi : module
        Mitsuba with its variant set.
    scene : Scene
        Camera, lens, sensor.
    marker : Marker
        The marker moved.
    displacements_m : (K, 3) ndarray
        Real-world displacements, one row per frame.
    spp, seed : int
        Samples per pixel; seed of the Monte Carlo and the noise.
    threshold_dn : float
        Binarisation level θ.
    full : bool
        Re-render every position (Mitsuba) instead of shifting the rest appearance by the
        exact sub-pixel image motion (the fast path's method).
    crop_px : int, optional
        Crop size (default from the predicted diameter).

    Returns
    -------
    VirtualTrack
    """
    cam = camera_model(scene)
    sensor = SensorResponse.from_scene(scene)
    rest = virtual_position(scene, marker, marker.position_m)
    uv0 = cam.project(rest)
    d = np.atleast_2d(np.asarray(displacements_m, float))
    truth = np.array(
        [cam.project(virtual_position(scene, marker, marker.position_m + x)) for x in d]
    )
    motion = float(np.abs(truth - uv0).max())
    from twin.optics.layout import scene_layout

    lay = next(m for m in scene_layout(scene).markers if m.id == marker.id)
    size = crop_px or 2 * int(np.ceil((lay.apparent_diameter_px + 2 * motion + 24) / 2))
    crop = centered_crop(scene, uv0, size)
    base = None if full else render_crop(mi, scene, marker, rest, crop, spp=spp, seed=seed)
    rng = np.random.default_rng(seed)
    haze = _haze_px(scene, marker, len(d), seed, cam.focal_px)
    rows = []
    for i, x in enumerate(d):
        if full:
            virt = virtual_position(scene, marker, marker.position_m + x)
            if haze is not None:  # the apparent direction, tilted by the turbulence
                dist = np.linalg.norm(virt - np.asarray(cam.position_m))
                virt = virt + cam.rotation.T @ np.array([*haze[i] / cam.focal_px * dist, 0.0])
            img = render_crop(
                mi, scene, marker, virt, crop, spp=spp, seed=derived_seed(seed, VIRTUAL, i)
            )
        else:
            du, dv = truth[i] - uv0 + (haze[i] if haze is not None else 0.0)
            img = cv2.warpAffine(
                base,
                np.float32([[1, 0, du], [0, 1, dv]]),
                base.shape[::-1],
                flags=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
            )
        img = img + np.float32(scene.illumination.background_radiance)
        frame = sensor.expose(img, scene.camera.exposure_s, rng)
        rows.append(_measure(frame, threshold_dn, sensor.dark_level_dn, crop))
    r = np.array(rows, float)
    return VirtualTrack(r[:, :2], r[:, 2:4], truth, r[:, 4], r[:, 5])


def _haze_px(scene: Scene, marker: Marker, frames: int, seed: int, focal_px: float):
    """Image motion (frames, 2) px of ``marker`` from the scene's atmosphere at the frame
    times k / fps (None without one). The truth stays the marker's own motion."""
    from twin.optics.turbulence_field import scene_field

    field = scene_field(scene.model_copy(update={"markers": (marker,)}), derived_seed(seed, HAZE))
    if field is None:
        return None
    t = np.arange(frames) / scene.camera.frame_rate_hz
    return field.tilts_rad(t)[:, 0, :] * focal_px


def single_marker_scene(base: Scene, marker: Marker, distance_m: float, **lens_update) -> Scene:
    """``base``'s camera (and its coaxial splitter) with ``marker`` moved onto the optical
    axis at ``distance_m``, seen directly, and the lens changed by ``lens_update`` (e.g.
    ``f_number``, ``focus_distance_m``); without the structure and its load (the marker's
    motion is the caller's)."""
    cam = np.asarray(base.camera.position_m, float)
    axis = np.asarray(base.camera.look_at_m, float) - cam
    pos = cam + axis / np.linalg.norm(axis) * distance_m
    mk = marker.model_copy(
        update={"attach_m": tuple(pos), "jig_offset_m": (0.0, 0.0, 0.0), "view": (), "node": None}
    )
    lens = base.lens.model_copy(update=lens_update)
    # the marker's motion is prescribed (not the structure's): no structure and no load
    return base.model_copy(update={"markers": (mk,), "lens": lens, "structure": None, "load": None})
