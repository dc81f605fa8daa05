"""How bright each marker's image will be: its expected peak, the sensor's saturation, and
the diameter the binarisation will see.

A marker's image is its in-focus disk (radiance L times the splitters' and mirrors'
photometric factor; for a corner cube, the radiance and the part of its aperture that
retroreflect at its mounting tilt, :mod:`twin.optics.retro`) convolved with the blur-
circle pillbox: the peak is L·min(1, (a/b)²) for a disk of radius a and a blur circle of
radius b (:mod:`twin.optics.psf`). The sensor turns it into DN
(:class:`twin.render.sensor_model.SensorResponse`); a marker saturates when its peak
plus four standard deviations of shot and read noise reaches the saturation level
(``Sensor.saturation_dn``), since the tracker flags a sample with any pixel at that
level and a disk holds hundreds of pixels near the peak."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin.optics.layout import SceneLayout, scene_layout
from twin.optics.psf import binarised_diameter, defocused_disk_profile
from twin.optics.retro import (
    cube_corner_effective_area,
    cube_corner_plateau,
    hollow_cube_plateau,
    retro_rim_scale,
)
from twin.render.appearance import photometric_factor
from twin.render.geometry import N_BK7, cube_apex_depth_m
from twin.render.mitsuba_scene import AIR_IOR
from twin.render.sensor_model import SensorResponse
from twin.scene.models import Scene

#: The stops of a typical telephoto lens, brightest first.
F_NUMBERS = (2.8, 4.0, 5.6, 8.0, 11.0, 16.0, 22.0, 32.0, 45.0, 64.0)
#: Dimmest plateau that binarised tracking at θ = 10 DN still reads robustly.
MIN_PEAK_DN = 30.0
#: Fraction of frames allowed a saturated pixel: the tracker flags a sample as soon as one
#: pixel of its window reaches the saturation level.
SATURATED_FRAMES = 0.01
#: The tracker's default binarisation level θ (DN), for the predicted binarised diameter.
DEFAULT_THRESHOLD_DN = 10.0


def _cube_terms(marker) -> tuple[float, float]:
    """A corner cube's image at its mounting tilt (:mod:`twin.optics.retro`): its radiance
    relative to the source's (a solid N-BK7 cube 0.998 facing, 0.918 tilted; a hollow
    aluminium one 0.758) and the fraction of its aperture that still retroreflects
    (Eckhardt's effective area: 1 facing); (1, 1) for the other kinds."""
    tilt = float(np.radians(marker.mount_tilt_deg))
    if marker.kind == "corner_cube":
        return cube_corner_plateau(tilt, N_BK7, AIR_IOR), cube_corner_effective_area(tilt, N_BK7)
    if marker.kind == "hollow_corner_cube":
        return hollow_cube_plateau(), cube_corner_effective_area(tilt, 1.0)
    return 1.0, 1.0


def peak_sigma_dn(peak_dn: float, sensor: SensorResponse) -> float:
    """Standard deviation (DN) of shot and read noise of a pixel whose mean is ``peak_dn``."""
    above = max(peak_dn - sensor.dark_level_dn, 0.0)
    electrons = min(above / sensor.gain_dn_per_e, sensor.full_well_e)
    return sensor.gain_dn_per_e * float(np.sqrt(electrons + sensor.read_noise_e**2))


def saturation_margin_sigma(peak_pixels: float) -> float:
    """Noise deviations to keep between the expected peak and the saturation level so that
    at most :data:`SATURATED_FRAMES` of the frames hold a saturated pixel, for an image
    with ``peak_pixels`` pixels at its peak level: z with N·(1 − Φ(z)) = that fraction
    (an image's plateau of 2,300 pixels needs 4.45σ; a single peak pixel 2.33σ)."""
    from scipy.stats import norm

    return float(norm.isf(SATURATED_FRAMES / max(peak_pixels, 1.0)))


def peak_saturates(peak_dn: float, sensor: SensorResponse, peak_pixels: float = 1.0) -> bool:
    """Whether an image whose expected peak is ``peak_dn`` over ``peak_pixels`` pixels will
    read a saturated pixel in more than :data:`SATURATED_FRAMES` of the frames (each
    flagged by the tracker): the peak plus :func:`saturation_margin_sigma` noise deviations
    reaches half a DN below ``saturation_dn`` (the read-out rounds to whole DN)."""
    margin = saturation_margin_sigma(peak_pixels) * peak_sigma_dn(peak_dn, sensor)
    return peak_dn + margin >= sensor.saturation_dn - 0.5


@dataclass(frozen=True)
class MarkerBrightness:
    """Expected brightness of one marker's image (noise-free means, DN)."""

    id: int
    #: In-focus level of the disk, before clipping (may exceed the saturation level).
    plateau_dn: float
    #: Expected peak of the blurred image, clipped at the saturation level.
    peak_dn: float
    #: The same before clipping (what the light would give a sensor that never saturates).
    unclipped_peak_dn: float
    #: Standard deviation of shot and read noise at the peak.
    peak_sigma_dn: float
    saturation_dn: int
    saturated: bool
    #: Pixels at (about) the peak level: the plateau of a disk larger than its blur.
    peak_pixels: float
    #: Diameter where the blurred profile crosses θ (None when the peak stays below θ).
    binarised_diameter_px: float | None


def image_terms(scene: Scene, layout: SceneLayout) -> list[tuple[float, float, float]]:
    """Per marker: the radiance of its in-focus image (the source's, through the splitters
    and mirrors, times a corner cube's plateau at its tilt), and the radii (px) of its
    in-focus disk and of its blur circle — a tilted cube retroreflects on part of its
    aperture only: a disk of that area; and its rim stops the returning light a little
    inside the aperture (:func:`twin.optics.retro.retro_rim_scale`)."""
    out = []
    for m, mk in zip(layout.markers, scene.markers, strict=True):
        plateau, area = _cube_terms(mk)
        radiance = scene.illumination.radiance * photometric_factor(scene, mk) * plateau
        disk_r = max(m.apparent_diameter_px - m.blur_px, 1e-9) / 2 * float(np.sqrt(area))
        if mk.kind in ("corner_cube", "hollow_corner_cube"):
            n = N_BK7 / AIR_IOR if mk.kind == "corner_cube" else 1.0
            disk_r *= retro_rim_scale(cube_apex_depth_m(mk.diameter_m), m.optical_path_m, n)
        out.append((float(radiance), float(disk_r), m.blur_px / 2))
    return out


def marker_brightness(
    scene: Scene,
    *,
    layout: SceneLayout | None = None,
    threshold_dn: float = DEFAULT_THRESHOLD_DN,
) -> list[MarkerBrightness]:
    """Expected peak, saturation and binarised diameter of every marker at rest.

    Parameters
    ----------
    scene : Scene
        Lens, sensor, exposure, illumination and markers.
    layout : SceneLayout, optional
        The scene's layout when already computed.
    threshold_dn : float
        Binarisation level θ for the predicted binarised diameter.

    Returns
    -------
    list of MarkerBrightness
        In the scene's marker order.
    """
    lay = layout or scene_layout(scene)
    sensor = SensorResponse.from_scene(scene)
    sat = sensor.saturation_dn
    exposure = scene.camera.exposure_s
    dark = sensor.dark_level_dn
    out = []
    for m, (radiance, disk_r, blur_r) in zip(lay.markers, image_terms(scene, lay), strict=True):
        fraction = float(defocused_disk_profile(np.zeros(1), disk_r, blur_r)[0])
        electrons = radiance * fraction * sensor.electrons_per_radiance_s * exposure
        plateau = radiance * sensor.electrons_per_radiance_s * exposure * sensor.gain_dn_per_e
        peak = float(sensor.mean_dn(radiance * fraction, exposure))
        cut = (threshold_dn - dark) / plateau if plateau > 0 else np.inf
        pixels = max(np.pi * max(disk_r - blur_r, 0.0) ** 2, 1.0)  # the flat top of the image
        diameter = None
        if 0 < cut < fraction:
            diameter = binarised_diameter(disk_r, blur_r, cut)
        out.append(
            MarkerBrightness(
                id=m.id,
                plateau_dn=float(plateau + dark),
                peak_dn=peak,
                unclipped_peak_dn=float(electrons * sensor.gain_dn_per_e + dark),
                peak_sigma_dn=peak_sigma_dn(peak, sensor),
                saturation_dn=sat,
                saturated=peak_saturates(peak, sensor, pixels),
                peak_pixels=pixels,
                binarised_diameter_px=diameter,
            )
        )
    return out


def desaturating_f_number(scene: Scene, f_numbers: tuple[float, ...] = F_NUMBERS) -> float | None:
    """The brightest stop above the scene's F-number at which no marker saturates."""
    for n in sorted(f for f in f_numbers if f > scene.lens.f_number):
        stopped = scene.model_copy(update={"lens": scene.lens.model_copy(update={"f_number": n})})
        if not any(b.saturated for b in marker_brightness(stopped)):
            return n
    return None


def saturation_problem(
    scene: Scene,
    brightness: list[MarkerBrightness],
    f_numbers: tuple[float, ...] = F_NUMBERS,
) -> str | None:
    """One sentence naming the saturating markers and the fixes, or None.

    The fixes: the first stop that keeps every marker below saturation, the exposure and
    the light level that would (each alone, at the scene's F-number).
    """
    hot = [b for b in brightness if b.saturated]
    if not hot:
        return None
    sat = hot[0].saturation_dn
    dark = scene.sensor.dark_level_dn
    # the exposure and the radiance scale the peak above the black level linearly
    scale = min(
        max(sat - 0.5 - saturation_margin_sigma(b.peak_pixels) * b.peak_sigma_dn - dark, 1.0)
        / (b.unclipped_peak_dn - dark)
        for b in hot
    )
    stop = desaturating_f_number(scene, f_numbers)
    fixes = [f"stop down to F/{stop:g} (lens.f_number)"] if stop else []
    fixes += [
        f"shorten camera.exposure_s to {scene.camera.exposure_s * scale * 1e3:.3g} ms",
        f"lower illumination.radiance ×{scale:.2g}",
    ]
    ids = [b.id for b in hot]
    return (
        f"markers {ids} saturate: expected peak {max(b.peak_dn for b in hot):.0f} DN reaches the "
        f"sensor's {sat}-DN saturation level, so the tracker rejects every sample: "
        + ", ".join(fixes[:-1])
        + f" or {fixes[-1]}"
    )
