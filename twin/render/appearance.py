"""Physically rendered marker appearances (Mitsuba) and their photometry."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from twin.optics.camera import CameraModel
from twin.optics.layout import SceneLayout, scene_layout
from twin.optics.mirrors import unfold_points
from twin.optics.view import mirror_chain
from twin.render.mitsuba_scene import CropSpec, marker_scene_dict
from twin.render.seeds import APPEARANCE, derived_seed
from twin.scene.models import Marker, Mirror, Scene

#: Default room (pixels) around a marker's image in its crop for its motion.
CROP_MARGIN_PX = 16


@dataclass(frozen=True)
class MarkerAppearance:
    """A marker rendered at rest: radiance image of its crop and where it sits."""

    marker_id: int
    image: np.ndarray  # (height, width) float32, scene radiance incl. photometric factor
    crop: CropSpec
    rest_uv_px: tuple[float, float]  # projected centre (full-sensor pixels)
    margin_px: int = CROP_MARGIN_PX  # how far the image may move inside the crop
    #: The same crop rendered ``oversample`` × finer (a sharp image, :func:`oversampling`):
    #: the fast path moves it on that grid and integrates each sensor pixel over it.
    fine: np.ndarray | None = None
    oversample: int = 1


def oversampling(blur_px: float, prescription: str = "ideal") -> int:
    """Film pixels across each sensor pixel for a marker's appearance: an image with a sharp
    edge moved by linear interpolation between whole pixels is smoothed by up to a pixel
    (its binarised centroid then reads 2–4× the pixel locking a camera has, measured in
    docs/tracking.md), so images blurred less than 1 px are rendered 8× finer and those
    under 3 px 4× finer, moved on that grid and integrated over each pixel; a real lens's
    traced PSF (applied at the sensor's pitch) keeps 1."""
    if prescription != "ideal":
        return 1
    return 8 if blur_px < 1.0 else 4 if blur_px < 3.0 else 1


def bin_pixels(fine: np.ndarray, n: int) -> np.ndarray:
    """Each sensor pixel's mean over the n × n film pixels it holds."""
    h, w = fine.shape[0] // n, fine.shape[1] // n
    return fine[: h * n, : w * n].reshape(h, n, w, n).mean(axis=(1, 3), dtype=np.float32)


def front_splitter(scene: Scene) -> Mirror | None:
    """The plate beam splitter in front of the lens: the one ``illumination.beam_splitter``
    names, else a beam splitter that some marker is seen through first (a daylight or LED
    scene with the dual-side optics names none, yet its direct markers are seen through
    it), else None."""
    ill = scene.illumination
    if ill.beam_splitter:
        return scene.mirror(ill.beam_splitter)
    if not any(m.kind == "beam_splitter" for m in scene.mirrors):
        return None  # the usual case: no marker loop
    for mk in scene.markers:
        if mk.view and scene.mirror(mk.view[0]).kind == "beam_splitter":
            return scene.mirror(mk.view[0])
    return None


def photometric_factor(scene: Scene, marker: Marker) -> float:
    """Fraction of the source radiance that reaches the camera through splitters/mirrors.

    Coaxial light folded by a 50/50 plate beam splitter reaches a direct-side marker by
    reflection and returns by transmission (R·T); a marker seen via the splitter's
    reflection is lit through it (T) and returns by reflection (R). Every other mirror on
    the way is passed twice (R²). Self-luminous markers and daylight pass each mirror once,
    and the splitter in front of the lens in transmission (T).
    """
    ill = scene.illumination
    if ill.kind == "coaxial":  # the splitter that folds the light is the one named
        splitter = scene.mirror(ill.beam_splitter) if ill.beam_splitter else None
    else:
        splitter = front_splitter(scene)
    others = [scene.mirror(n) for n in marker.view if splitter is None or n != splitter.name]
    if ill.kind == "coaxial":
        f = splitter.reflectance * splitter.transmittance if splitter else 1.0
        return f * math.prod(m.reflectance**2 for m in others)
    f = 1.0
    if splitter is not None:
        f = splitter.reflectance if splitter.name in marker.view else splitter.transmittance
    return f * math.prod(m.reflectance for m in others)


def virtual_position(scene: Scene, marker: Marker, real_position_m: np.ndarray) -> np.ndarray:
    """Where the camera sees a marker at ``real_position_m`` (unfolded through its mirrors)."""
    return unfold_points(real_position_m, mirror_chain(scene, marker))


def centered_crop(scene: Scene, uv_px: np.ndarray, size_px: int) -> CropSpec:
    """A square crop of ``size_px`` around a pixel position, shifted to stay on the sensor."""
    w, h = scene.sensor.resolution_px
    u0 = min(max(round(uv_px[0]) - size_px // 2, 0), w - size_px)
    v0 = min(max(round(uv_px[1]) - size_px // 2, 0), h - size_px)
    return CropSpec(int(u0), int(v0), size_px, size_px)


def marker_crops(
    scene: Scene, *, margin_px: int = CROP_MARGIN_PX, layout: SceneLayout | None = None
) -> list[CropSpec]:
    """A crop for every marker around its predicted image, inside the sensor."""
    crops = []
    for m in (layout or scene_layout(scene)).markers:
        size = 2 * math.ceil((m.apparent_diameter_px * 1.05 + 2 * margin_px) / 2)
        crops.append(centered_crop(scene, np.array([m.u_px, m.v_px]), size))
    return crops


def render_crop(
    mi: ModuleType,
    scene: Scene,
    marker: Marker,
    virtual_m: np.ndarray,
    crop: CropSpec,
    *,
    spp: int,
    seed: int,
    camera: CameraModel | None = None,
    oversample: int = 1,
) -> np.ndarray:
    """Radiance image of one marker in one crop of the sensor (Mitsuba, thin lens).

    Parameters
    ----------
    mi : module
        Mitsuba with its variant set (:func:`twin.backend.load_mitsuba`).
    scene : Scene
        Camera, lens, sensor and light.
    marker : Marker
        The marker rendered.
    virtual_m : (3,) ndarray
        Its position, already unfolded through any mirrors.
    crop : CropSpec
        The part of the full sensor rendered.
    spp, seed : int
        Samples per pixel and sampler seed.
    camera : CameraModel, optional
        A displaced camera (sway); default the scene's.
    oversample : int
        Film pixels across each sensor pixel (``spp`` is then shared among them: the same
        samples per sensor pixel).

    Returns
    -------
    (height · oversample, width · oversample) ndarray of float32
        Radiance per (film) pixel (relative units; the sensor model turns it into DN).
    """
    d = marker_scene_dict(
        mi,
        scene,
        marker,
        np.asarray(virtual_m, float),
        crop,
        spp=max(1, spp // oversample**2),
        seed=seed,
        oversample=oversample,
        camera_position_m=None if camera is None else np.asarray(camera.position_m),
        camera_rotation=None if camera is None else camera.rotation,
        radiance=scene.illumination.radiance,
    )
    img = np.array(mi.render(mi.load_dict(d)), dtype=np.float32)[..., 0]
    if scene.lens.prescription != "ideal":
        origin = scene.camera.position_m if camera is None else camera.position_m
        img = real_lens_blur(scene, img, float(np.linalg.norm(np.asarray(virtual_m) - origin)))
    return img * np.float32(photometric_factor(scene, marker))


def real_lens_blur(scene: Scene, sharp: np.ndarray, distance_m: float) -> np.ndarray:
    """A marker's in-focus image blurred by the real lens's traced PSF at its distance
    (twin.optics.real_lens; energy kept, the crop's size kept)."""
    from scipy.signal import fftconvolve

    from twin.optics.real_lens import real_lens

    lens = scene.lens
    kernel = real_lens(lens.focal_length_m, lens.f_number, lens.focus_distance_m).psf_kernel(
        distance_m, scene.sensor.pixel_pitch_m
    )
    return np.clip(fftconvolve(sharp, kernel, mode="same"), 0.0, None).astype(np.float32)


def render_appearances(
    mi: ModuleType,
    scene: Scene,
    *,
    spp: int,
    seed: int = 0,
    margin_px: int = CROP_MARGIN_PX,
    progress: Callable[[int, int], None] | None = None,
    layout: SceneLayout | None = None,
) -> list[MarkerAppearance]:
    """Render every marker once at rest (the fast path's physical input).

    Parameters
    ----------
    mi : module
        Mitsuba with its variant set.
    scene : Scene
        The set-up.
    spp, seed : int
        Samples per pixel and seed.
    margin_px : int
        Room around each image for its motion (see :func:`motion_margin_px`); the fast path
        refuses a frame where a marker leaves it.
    progress : callable, optional
        ``progress(done, total)`` per marker.
    layout : SceneLayout, optional
        The scene's optical layout where the caller has it (camera, mirror chains, crops).

    Returns
    -------
    list of MarkerAppearance
        In the scene's marker order.
    """
    lay = layout or scene_layout(scene)
    cam = lay.camera
    out = []
    crops = marker_crops(scene, margin_px=margin_px, layout=lay)
    for i, (mk, crop) in enumerate(zip(scene.markers, crops, strict=True)):
        virt = unfold_points(mk.position_m, lay.chains[i])
        n = (
            1
            if mk.kind == "printed"
            else oversampling(lay.markers[i].blur_px, scene.lens.prescription)
        )
        crop, rest, drawn = _distorted_placement(scene, cam, virt, crop)
        img = render_crop(
            mi,
            scene,
            mk,
            virt,
            drawn,
            spp=spp,
            seed=derived_seed(seed, APPEARANCE, i),
            oversample=n,
        )
        fine = img if n > 1 else None
        native = bin_pixels(img, n) if n > 1 else img
        out.append(MarkerAppearance(mk.id, native, crop, rest, margin_px, fine, n))
        if progress:
            progress(i + 1, len(scene.markers))
    return out


def _distorted_placement(
    scene: Scene, cam: CameraModel, virt: np.ndarray, crop: CropSpec
) -> tuple[CropSpec, tuple[float, float], CropSpec]:
    """Where an appearance goes: (its crop in the frame, its image centre there, the crop
    Mitsuba renders). Mitsuba's thin lens images as a pinhole; a distorting lens
    (``lens.distortion``) moves the image by the distortion at its centre (over a marker's
    few dozen pixels its change is far below a pixel): the pinhole crop is rendered and
    placed the whole pixels nearer the distorted centre, the fast path moving it the rest
    of the way as it moves the motion."""
    uv = cam.project(virt)
    if not cam.distorted:
        return crop, (float(uv[0]), float(uv[1])), crop
    ideal = cam.pinhole().project(virt)
    drawn = centered_crop(scene, ideal, crop.width)
    du, dv = (round(float(x)) for x in uv - ideal)
    placed = CropSpec(drawn.u0 + du, drawn.v0 + dv, drawn.width, drawn.height)
    return placed, (float(ideal[0]) + du, float(ideal[1]) + dv), drawn


def motion_margin_px(
    scene: Scene, marker_displacement_m: np.ndarray, *, layout: SceneLayout | None = None
) -> int:
    """Crop margin that holds every marker's image over a record: its largest image motion
    (displacement over the smallest scaling factor, plus the camera sway) and 4 px."""
    lay = layout or scene_layout(scene)
    sf = (
        min(
            min(m.sf_lateral_projection_mm_per_px, m.sf_vertical_projection_mm_per_px)
            for m in lay.markers
        )
        * 1e-3
    )
    motion = float(np.abs(marker_displacement_m).max()) / sf if marker_displacement_m.size else 0.0
    sway = max(abs(a) for a in scene.camera.sway_amplitude_rad) * lay.camera.focal_px
    return math.ceil(motion + sway) + 4
