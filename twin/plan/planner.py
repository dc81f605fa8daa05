"""Layout planner: focus distance and F-number that keep every marker inside the depth of
field at the permissible blur, with the predictions a field engineer needs per marker.

Focus: the distance D that makes the blur equal at the nearest and furthest marker —
from Eq. (3.4), D = 2·d_min·d_max/(d_min + d_max) (for D ≫ f). F-number: the smallest of
the available ones whose blur at both ends stays within the permissible blur (the
brightest image that is sharp enough). Displacement resolution, per marker axis: the
tracking's error from first principles (:mod:`twin.plan.noise` through
:mod:`twin.plan.accuracy`: the sensor's shot and read noise through the marker's blurred
image into the binarised centroid or DIC, plus the pixel locking over the record's own
motion) times the axis's scaling factor, and the heat haze in quadrature. Nothing in it is
fitted to a run: ``experiments/noise_holdout.py`` checks it on scenes drawn at random.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from twin.optics.calibration_budget import scene_gain_uncertainty
from twin.optics.dof import blur_diameter, depth_of_field
from twin.optics.layout import scene_layout
from twin.optics.turbulence_field import haze_simulated, scene_haze_error_rad
from twin.plan.accuracy import tracking_noise
from twin.plan.brightness import F_NUMBERS, desaturating_f_number, marker_brightness
from twin.plan.checks import measurability_problems
from twin.scene.models import Scene


def balanced_focus_m(d_min_m: float, d_max_m: float) -> float:
    """Focus distance with equal blur at both ends: the harmonic mean 2ab/(a + b)."""
    return 2 * d_min_m * d_max_m / (d_min_m + d_max_m)


def smallest_f_number(
    focal_length_m: float,
    focus_m: float,
    d_min_m: float,
    d_max_m: float,
    blur_m: float,
    f_numbers: tuple[float, ...] = F_NUMBERS,
) -> float | None:
    """The brightest available F-number keeping the blur at both ends within ``blur_m``."""
    for n in sorted(f_numbers):
        worst = max(float(blur_diameter(d, focal_length_m, n, focus_m)) for d in (d_min_m, d_max_m))
        if worst <= blur_m:
            return n
    return None


def marker_capacity(
    focal_length_m: float,
    f_number: float,
    focus_m: float,
    marker_m: float,
    d_min_m: float,
    d_max_m: float,
    pitch_m: float,
    sensor_px: int,
) -> int:
    """How many markers spread evenly over [d_min, d_max] fit side by side along a sensor
    line of ``sensor_px`` pixels without overlapping (Eq. (3.6) with Eq. (3.5) diameters)."""
    from twin.optics.dof import apparent_diameter

    n = 1
    while n < 1000:
        ds = [d_min_m + (d_max_m - d_min_m) * i / max(n, 1) for i in range(n + 1)]
        total = (
            sum(
                float(apparent_diameter(d, marker_m, focal_length_m, f_number, focus_m)) for d in ds
            )
            / pitch_m
        )
        if total > sensor_px:
            return n
        n += 1
    return n


@dataclass(frozen=True)
class MarkerPrediction:
    """What the planner predicts for one marker of a set-up.

    ``noise_lateral_mm`` and ``noise_vertical_mm`` are the tracking's expected RMSE along
    each axis (:func:`twin.plan.accuracy.tracking_noise` times the axis's scaling factor)
    in the run of the scene as written — its images where its geometry puts them on the
    pixel grid — and ``noise_resolution_mm`` the larger; ``noise_*_range_mm`` the least and
    most a centroid marker may read over its image's sub-pixel placements and
    ``field_*_mm`` their root mean square: what the same set-up reads in the field, where
    the image's placement is not known to a pixel (for DIC, not placement-bound: the
    ranges None, the field figures the scene's). ``resolution_mm`` (``field_resolution_mm``)
    is the larger axis and, where the scene has an ``[atmosphere]``, the heat haze's image
    motion (``haze_mm``) in quadrature; without one ``haze_mm`` and
    ``haze_without_fiducial_mm`` are None and ``haze_note`` says why. The planner's choices
    (lenses, stops, marker positions) rank by the field figures.
    ``gain_uncertainty_percent`` is the calibrated gain's 1σ from the scene's
    ``[calibration]`` budget: the accuracy a calibrated reading has beside its noise.
    """

    id: int
    optical_path_m: float
    blur_px: float
    apparent_diameter_px: float
    sf_lateral_mm_per_px: float
    sf_vertical_mm_per_px: float
    binarised_diameter_px: float | None
    peak_dn: float
    saturated: bool
    noise_resolution_mm: float
    noise_lateral_mm: float
    noise_vertical_mm: float
    noise_lateral_range_mm: tuple[float, float] | None
    noise_vertical_range_mm: tuple[float, float] | None
    field_lateral_mm: float
    field_vertical_mm: float
    haze_mm: float | None
    haze_without_fiducial_mm: float | None
    haze_note: str | None
    resolution_mm: float
    field_resolution_mm: float
    gain_uncertainty_percent: float

    def as_dict(self) -> dict:
        """Plain mapping for JSON (a figure that cannot be had — a marker whose image
        leaves its window — is None)."""
        return {
            k: None if isinstance(v, float) and not np.isfinite(v) else v
            for k, v in asdict(self).items()
        }


@dataclass(frozen=True)
class Plan:
    """A proposed lens setting and what it predicts."""

    focus_distance_m: float
    f_number: float
    focal_length_m: float
    near_m: float
    far_m: float
    markers: list[MarkerPrediction] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def plan(scene: Scene, *, f_numbers: tuple[float, ...] = F_NUMBERS) -> Plan:
    """Choose focus and F-number for a scene's camera and markers; predict per marker.

    The focus gives equal blur at the nearest and furthest marker; the F-number is the
    brightest of ``f_numbers`` that keeps both within the permissible blur [Eq. (3.4)].

    Parameters
    ----------
    scene : Scene
        Camera position, lens focal length, sensor and markers.
    f_numbers : tuple of float
        The lens's stops, brightest first.

    Returns
    -------
    Plan
        Focus, F-number, depth of field, per-marker predictions (diameter, blur, scaling
        factors, peak DN, resolution) and ``problems``; raises nothing: when no F-number
        works, ``problems`` says which constraint fails.
    """
    lay = scene_layout(scene)
    paths = [m.optical_path_m for m in lay.markers]
    d_min, d_max = min(paths), max(paths)
    lens, pitch = scene.lens, scene.sensor.pixel_pitch_m
    blur_m = lens.permissible_blur_px * pitch
    focus = balanced_focus_m(d_min, d_max)
    f_num = smallest_f_number(lens.focal_length_m, focus, d_min, d_max, blur_m, f_numbers)
    problems = []
    if f_num is None:
        need = (
            max(
                float(blur_diameter(d, lens.focal_length_m, max(f_numbers), focus))
                for d in (d_min, d_max)
            )
            / pitch
        )
        problems.append(
            f"no F-number up to F/{max(f_numbers):g} keeps {d_min:.2f}–{d_max:.2f} m within "
            f"{lens.permissible_blur_px:g} px of blur (F/{max(f_numbers):g} still gives "
            f"{need:.0f} px): permit more blur, use a shorter lens or shorten the marker span"
        )
        f_num = max(f_numbers)
    new_lens = lens.model_copy(update={"focus_distance_m": focus, "f_number": f_num})
    proposed = scene.model_copy(update={"lens": new_lens})
    if any(b.saturated for b in marker_brightness(proposed)):
        # stopping down only sharpens: the first stop that desaturates keeps the blur
        darker = desaturating_f_number(proposed, f_numbers)
        if darker is not None:
            f_num = darker
            new_lens = new_lens.model_copy(update={"f_number": f_num})
            proposed = scene.model_copy(update={"lens": new_lens})
    near, far, _ = depth_of_field(lens.focal_length_m, f_num, focus, blur_m)
    rows = predictions(proposed)
    problems += measurability_problems(proposed, skip=("blur",))  # the F-number checks it
    return Plan(focus, f_num, lens.focal_length_m, float(near), float(far), rows, problems)


#: Why a plan has no heat-haze figure.
NO_ATMOSPHERE = (
    "no [atmosphere] in the scene: heat haze not simulated (outdoors it can dominate the "
    "resolution; docs/haze.md)"
)


def predictions(
    scene: Scene, *, displacement_m: np.ndarray | None = None
) -> list[MarkerPrediction]:
    """Per marker for the scene as it is: blur, apparent diameter [Eq. (3.5)] and the
    binarised diameter at θ = 10 DN, scaling factors, peak brightness (DN) and whether it
    saturates, the displacement resolution the twin expects (mm), the heat haze's share of it
    (``haze_mm``: None with ``haze_note`` where the scene has no ``[atmosphere]``) and the
    calibrated gain's 1σ uncertainty from the scene's ``[calibration]`` budget (%).
    ``displacement_m`` ((S, markers, 2) lateral and vertical samples, m) replaces the
    scene's FE response where the motion is prescribed (a sweep's case)."""
    lay = scene_layout(scene)
    rows = []
    bright = marker_brightness(scene, layout=lay)
    paths = np.array([m.optical_path_m for m in lay.markers])
    gain = scene_gain_uncertainty(scene, paths)
    haze = scene_haze_error_rad(scene) * paths * 1e3  # mm at the marker, per axis
    alone = scene_haze_error_rad(scene, fiducial=False) * paths * 1e3
    # without an [atmosphere] no haze is simulated: no number (the air is not known to be
    # still), and the resolution is the tracking's scatter alone
    simulated = haze_simulated(scene)
    errors = tracking_noise(scene, lay, displacement_m=displacement_m)
    for m, b, g, h, a, err in zip(lay.markers, bright, gain, haze, alone, errors, strict=True):
        lateral = m.sf_lateral_mm_per_px * err.total_px[0]
        vertical = m.sf_vertical_mm_per_px * err.total_px[1]
        noise = max(lateral, vertical)
        fx, fy = err.field_px
        field = (m.sf_lateral_mm_per_px * fx, m.sf_vertical_mm_per_px * fy)
        spread = [None, None]
        for a, sf in ((0, m.sf_lateral_mm_per_px), (1, m.sf_vertical_mm_per_px)):
            if err.range_px is not None:
                spread[a] = (sf * err.range_px[a][0], sf * err.range_px[a][1])
        rows.append(
            MarkerPrediction(
                id=m.id,
                optical_path_m=m.optical_path_m,
                blur_px=m.blur_px,
                apparent_diameter_px=m.apparent_diameter_px,
                sf_lateral_mm_per_px=m.sf_lateral_mm_per_px,
                sf_vertical_mm_per_px=m.sf_vertical_mm_per_px,
                binarised_diameter_px=b.binarised_diameter_px,
                peak_dn=b.peak_dn,
                saturated=b.saturated,
                # the tracking's scatter and, where the scene has an atmosphere, the heat
                # haze's image motion (independent: added in quadrature)
                noise_resolution_mm=noise,
                noise_lateral_mm=lateral,
                noise_vertical_mm=vertical,
                noise_lateral_range_mm=spread[0],
                noise_vertical_range_mm=spread[1],
                field_lateral_mm=field[0],
                field_vertical_mm=field[1],
                haze_mm=float(h) if simulated else None,
                haze_without_fiducial_mm=float(a) if simulated else None,
                haze_note=None if simulated else NO_ATMOSPHERE,
                resolution_mm=float(np.hypot(noise, h)),
                field_resolution_mm=float(np.hypot(max(field), h)),
                # the calibrated gain's 1σ ([calibration] budget): accuracy beside noise
                gain_uncertainty_percent=100 * float(g),
            )
        )
    return rows


def capacity_note(scene: Scene, plan_: Plan) -> int:
    """Markers that would fit in a line along the sensor's long side (§3.2.3's "18 or more")."""
    lay = scene_layout(scene)
    paths = [m.optical_path_m for m in lay.markers]
    mk = scene.markers[0]
    return marker_capacity(
        plan_.focal_length_m,
        plan_.f_number,
        plan_.focus_distance_m,
        mk.diameter_m,
        min(paths),
        max(paths),
        scene.sensor.pixel_pitch_m,
        max(scene.sensor.resolution_px),
    )


__all__ = [
    "MarkerPrediction",
    "Plan",
    "balanced_focus_m",
    "capacity_note",
    "marker_capacity",
    "plan",
    "predictions",
    "smallest_f_number",
]
