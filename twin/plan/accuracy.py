"""What each marker's tracking will scatter by, for a scene as written: its expected image in
its tracking window, through the sensor, into the estimator the run uses
(:mod:`twin.plan.noise`) — one model for the plan and the run.

Corner cubes and LEDs (binarised moments at θ = 10 DN, as ``twin run``): the blurred disk
image of :func:`twin.plan.brightness.image_terms` in the window of
:func:`twin.plan.windows.tracking_windows`, moved as the record's own
image motion moves it (the FE response, :func:`twin.plan.windows.motion_samples_px`) for the pixel
locking; the rest position is the mean of :func:`twin.tracking.convert.quiet_frames`.
Printed targets (DIC over the target's image): the speckle print the render uses
(:func:`twin.render.geometry.speckle_pattern`), integrated over each pixel and blurred by the
pillbox, on its backdrop; with one fiducial the Eq. (4.1) compensation adds the fiducial's
errors to every marker's; DIC's own error on that image over the record's motion stands for
its interpolation bias. Not modelled: Monte Carlo render noise and motion blur within an
exposure.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates
from scipy.signal import fftconvolve

from twin.optics.layout import SceneLayout
from twin.plan.brightness import DEFAULT_THRESHOLD_DN, image_terms
from twin.plan.noise import MarkerImage, TrackingNoise, centroid_noise, dic_sigma_px
from twin.plan.windows import motion_samples_px, record_motion_px, tracking_windows
from twin.render.geometry import speckle_pattern
from twin.render.mitsuba_scene import BACKDROP_REFLECTANCE
from twin.render.sensor_model import SensorResponse
from twin.scene.models import Scene
from twin.tracking.convert import quiet_frames
from twin.tracking.rois import ROI_MARGIN_PX
from twin.tracking.track import tracked_by_dic


def pillbox(radius_px: float) -> np.ndarray:
    """A normalised blur-circle kernel of ``radius_px`` (pixel-integrated, 4 × 4
    sub-samples)."""
    n = int(np.ceil(radius_px + 1))
    o = (np.arange(4) + 0.5) / 4 - 0.5
    g = np.arange(-n, n + 1)
    y = g[:, None, None, None] + o[None, None, :, None]
    x = g[None, :, None, None] + o[None, None, None, :]
    k = (np.hypot(x, y) <= radius_px).mean(axis=(2, 3))
    return k / k.sum()


def printed_image(
    side_px: float, blur_radius_px: float, seed: int, *, margin_px: int = 4
) -> np.ndarray:
    """Reflectance image of a printed speckle target ``side_px`` across on its backdrop,
    integrated over each pixel (4 × 4 sub-samples of the print) and blurred by the blur
    circle; the target centred in a window ``margin_px`` wider on each side."""
    pattern = speckle_pattern(seed=seed)
    n = pattern.shape[0]
    size = int(np.ceil(side_px)) + 2 * margin_px
    o = (np.arange(4) + 0.5) / 4 - 0.5
    c = (size - 1) / 2
    t = (np.arange(size)[:, None] + o[None, :] - c) / side_px + 0.5  # print coordinates 0..1
    ty, tx = np.meshgrid(t.ravel(), t.ravel(), indexing="ij")
    inside = (tx >= 0) & (tx < 1) & (ty >= 0) & (ty < 1)
    val = map_coordinates(pattern, [ty * n - 0.5, tx * n - 0.5], order=1, mode="nearest")
    img = np.where(inside, val, BACKDROP_REFLECTANCE).reshape(size, 4, size, 4).mean(axis=(1, 3))
    if blur_radius_px >= 0.5:
        pad = int(np.ceil(blur_radius_px + 1))
        img = np.pad(img, pad, mode="constant", constant_values=BACKDROP_REFLECTANCE)
        img = fftconvolve(img, pillbox(blur_radius_px), mode="same")[pad:-pad, pad:-pad]
    return img


def tracking_noise(
    scene: Scene, layout: SceneLayout, *, displacement_m: np.ndarray | None = None
) -> list[TrackingNoise]:
    """Every marker's expected displacement error (px, lateral and vertical) in the run
    that ``twin run`` makes of ``scene``: the binarised centroid's (or DIC's) random scatter
    and pixel locking over the record's motion — its FE response, or ``displacement_m``
    ((S, markers, 2) lateral and vertical samples, m) where the motion is prescribed."""
    sensor = SensorResponse.from_scene(scene)
    per_e = sensor.electrons_per_radiance_s * scene.camera.exposure_s
    terms = image_terms(scene, layout)
    if tracked_by_dic(scene):
        return _dic_noise(scene, layout, sensor, per_e, terms)
    motion = motion_samples_px(scene, layout, displacement_m)
    peak = None if displacement_m is None else np.abs(motion).max(axis=(0, 2))
    windows = tracking_windows(
        scene, layout, record_motion_px(scene, layout) if peak is None else peak
    )
    u0, v0 = scene.sensor.roi_box[:2]
    rest = quiet_frames(scene)
    n_rest = rest.stop - rest.start
    out = []
    for j, (m, w, (radiance, disk_r, blur_r)) in enumerate(
        zip(layout.markers, windows, terms, strict=True)
    ):
        image = MarkerImage(
            disk_radius_px=disk_r,
            blur_radius_px=blur_r,
            peak_e=radiance * per_e,
            background_e=scene.illumination.background_radiance * per_e,
            centre_px=(m.u_px - u0 - w.x0, m.v_px - v0 - w.y0),
            shape=(w.height, w.width),
        )
        out.append(
            centroid_noise(
                image,
                sensor,
                motion[:, j],
                threshold_dn=DEFAULT_THRESHOLD_DN,
                rest_frames=n_rest,
            )
        )
    return out


def dic_systematic_px(
    image_dn: np.ndarray, subset_px: int, motion_px: np.ndarray, saturation_dn: int
) -> tuple[float, float]:
    """DIC's own error on the noise-free expected image over a record (its interpolation
    bias, the printed targets' counterpart of pixel locking): the image moved exactly by
    each instant's motion (a Fourier phase ramp, as the render moves printed textures),
    tracked against itself at rest by the run's DIC, RMS of (measured − motion) per axis.

    Parameters
    ----------
    image_dn : (H, W) ndarray
        The target's expected image at rest, DN, on its backdrop.
    subset_px : int
        The run's subset side (odd).
    motion_px : (S, 2) ndarray
        The record's image motion (u, v) at instants in time order.
    saturation_dn : int
        The sensor's saturation level.
    """
    from twin.render.frames import fourier_shift
    from twin.tracking.dic import DicOptions, dic_displacements
    from twin.tracking.facets import Facet

    motion = np.asarray(motion_px, float).reshape(-1, 2)
    pad = int(np.ceil(np.abs(motion).max())) + 4
    ref = np.pad(np.asarray(image_dn, float), pad, mode="edge")
    frames = [fourier_shift(ref, du, dv) for du, dv in motion]
    h, w = ref.shape
    half = subset_px // 2
    facet = Facet(0, w // 2 - half, h // 2 - half, 2 * half + 1)
    opts = DicOptions(saturation_dn=saturation_dn)
    d, _, flags = dic_displacements(ref, frames, [facet], options=opts)
    ok = flags[:, 0] == 0
    if not ok.any():
        return np.inf, np.inf
    err = d[ok, 0] - motion[ok]
    return float(np.sqrt(np.mean(err[:, 0] ** 2))), float(np.sqrt(np.mean(err[:, 1] ** 2)))


def _dic_noise(scene, layout, sensor, per_e, terms) -> list[TrackingNoise]:
    """DIC of each printed target's image (the subset: the target's ROI less its margin):
    Pan et al.'s σ of one frame with the rest mean's, and DIC's own error on the
    expected image over the record's motion (:func:`dic_systematic_px`); with one fiducial
    (Eq. 4.1) its errors add to every other's."""
    rest = quiet_frames(scene)
    n_rest = max(rest.stop - rest.start, 1)
    motion = motion_samples_px(scene, layout)
    out = []
    for j, (mk, m, (radiance, _disk_r, blur_r)) in enumerate(
        zip(scene.markers, layout.markers, terms, strict=True)
    ):
        side = max(m.apparent_diameter_px - m.blur_px, 1.0)
        subset = (
            2 * int(np.ceil((m.apparent_diameter_px + 2 * ROI_MARGIN_PX) / 2)) - 2 * ROI_MARGIN_PX
        )
        margin = max((subset - int(np.ceil(side))) // 2, 0) + 1
        img = printed_image(side, blur_r, mk.id, margin_px=margin) * radiance * per_e
        sx, sy = dic_sigma_px(img, sensor)
        scale = np.sqrt(1 + 1 / n_rest)
        dn = np.minimum(img * sensor.gain_dn_per_e + sensor.dark_level_dn, sensor.saturation_dn)
        odd = subset - (1 - subset % 2)  # the run's subset: the inner ROI's side, made odd
        bias = dic_systematic_px(dn, odd, motion[:, j], sensor.saturation_dn)
        out.append(TrackingNoise((sx * scale, sy * scale), bias))
    fiducials = [j for j, mk in enumerate(scene.markers) if mk.fiducial]
    if len(fiducials) == 1:
        f = out[fiducials[0]]
        out = [n if j == fiducials[0] else _with_fiducial(n, f) for j, n in enumerate(out)]
    return out


def _with_fiducial(n: TrackingNoise, f: TrackingNoise) -> TrackingNoise:
    """A marker's errors after the Eq. (4.1) compensation by fiducial ``f``: each added
    in quadrature (independent targets)."""
    return TrackingNoise(
        (
            float(np.hypot(n.random_px[0], f.random_px[0])),
            float(np.hypot(n.random_px[1], f.random_px[1])),
        ),
        (
            float(np.hypot(n.locking_px[0], f.locking_px[0])),
            float(np.hypot(n.locking_px[1], f.locking_px[1])),
        ),
    )
