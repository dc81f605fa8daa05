"""One case of a sweep: a single-marker scene built from the parameters, scored.

``kind="optics"`` returns the predictions only (no rendering, microseconds);
``kind="render"`` renders the marker moving vertically by ``amplitude·sin`` over
``frames`` frames (Mitsuba, seeded), reads it out with noise, tracks it by binarised
moments and scores the displacement against the motion it was given.
"""

from __future__ import annotations

import numpy as np
from pydantic import ValidationError

from twin.errors import TwinError
from twin.optics.dof import depth_of_field, focus_for_blur
from twin.scene.io import format_validation_error
from twin.scene.models import Scene
from twin.sweep.spec import OPTICS_SCORES, SweepSpec

_MI: list = []


def _mitsuba():
    """Mitsuba for this process, one render thread and one OpenCV thread (sweep workers
    run side by side, a process per core)."""
    if not _MI:
        import cv2

        cv2.setNumThreads(1)
        from twin.backend import load_mitsuba

        mi = load_mitsuba("llvm_ad_mono")  # sets libLLVM before Dr.Jit is imported
        import drjit as dr

        dr.set_thread_count(1)
        _MI.append(mi)
    return _MI[0]


def case_scene(base: Scene, spec: SweepSpec, params: dict[str, float]) -> Scene:
    """``base`` with the studied marker alone on the optical axis and ``params`` applied."""
    from twin.plan.planner import predictions
    from twin.validate.virtual import single_marker_scene

    marker = next((m for m in base.markers if m.id == spec.marker), None)
    if marker is None:
        raise ValueError(f"marker: the base scene has no marker {spec.marker}")
    if "marker_diameter_m" in params:
        marker = marker.model_copy(update={"diameter_m": params["marker_diameter_m"]})
    lens = {k: params[k] for k in ("f_number", "focus_distance_m", "focal_length_m") if k in params}
    if "distance_m" in params:
        distance = params["distance_m"]
    else:
        cam = np.asarray(base.camera.position_m, float)
        distance = float(np.linalg.norm(np.asarray(marker.position_m) - cam))
    if "blur_px" in params:
        f = lens.get("focal_length_m", base.lens.focal_length_m)
        n = lens.get("f_number", base.lens.f_number)
        eps = params["blur_px"] * base.sensor.pixel_pitch_m
        lens["focus_distance_m"] = float(focus_for_blur(distance, eps, f, n))
    sc = single_marker_scene(base, marker, distance, **lens)
    updates = {}
    if "read_noise_e" in params:
        updates["sensor"] = sc.sensor.model_copy(update={"read_noise_e": params["read_noise_e"]})
    if "exposure_s" in params:
        updates["camera"] = sc.camera.model_copy(update={"exposure_s": params["exposure_s"]})
    if "radiance" in params:
        updates["illumination"] = sc.illumination.model_copy(
            update={"radiance": params["radiance"]}
        )
    if "cn2_m23" in params or "crosswind_m_s" in params:
        from twin.scene.atmosphere_models import Atmosphere

        atm = base.atmosphere or Atmosphere()
        change = {k: params[k] for k in ("cn2_m23", "crosswind_m_s") if k in params}
        updates["atmosphere"] = atm.model_copy(update=change)
    sc = sc.model_copy(update=updates) if updates else sc
    if spec.peak_dn is not None:
        peak = predictions(sc)[0].peak_dn
        dark = sc.sensor.dark_level_dn
        scale = (spec.peak_dn - dark) / max(peak - dark, 1e-9)
        ill = sc.illumination.model_copy(update={"radiance": sc.illumination.radiance * scale})
        sc = sc.model_copy(update={"illumination": ill})
    try:  # model_copy does not validate: check the case's scene as a whole
        return Scene.model_validate(sc.model_dump())
    except ValidationError as exc:
        raise format_validation_error("case scene", exc) from None


#: A case's marker moves vertically as amplitude · sin(2π k / CASE_PERIOD_FRAMES).
CASE_PERIOD_FRAMES = 20


def case_motion_m(amplitude_m: float, frames: int) -> np.ndarray:
    """(frames, 3) the prescribed motion of a case's marker (vertical sinusoid)."""
    t = np.arange(frames)
    motion = np.zeros((frames, 3))
    motion[:, 1] = amplitude_m * np.sin(2 * np.pi * t / CASE_PERIOD_FRAMES)
    return motion


def optics_scores(scene: Scene, motion_m: np.ndarray | None = None) -> dict:
    """Predictions for the (single) marker of ``scene`` moving by ``motion_m``
    ((frames, 3), m; still without)."""
    from twin.plan.planner import predictions

    moves = None if motion_m is None else np.asarray(motion_m)[:, None, :2]
    p = predictions(scene, displacement_m=moves)[0]
    lens = scene.lens
    near, far, _ = depth_of_field(
        lens.focal_length_m,
        lens.f_number,
        lens.focus_distance_m,
        lens.permissible_blur_px * scene.sensor.pixel_pitch_m,
    )
    return {
        "blur_px": p.blur_px,
        "apparent_diameter_px": p.apparent_diameter_px,
        "sf_mm_per_px": p.sf_vertical_mm_per_px,
        "in_dof": float(near <= p.optical_path_m <= far),
        "predicted_peak_dn": p.peak_dn,
        # a sweep maps set-ups: the field figure, not where one case's image happens to
        # fall on the pixel grid (on the optical axis: a pixel corner, a special place)
        "predicted_resolution_mm": p.field_resolution_mm,
        "focus_distance_m": lens.focus_distance_m,
    }


def case_cost(base: Scene, spec: SweepSpec, params: dict[str, float]) -> float:
    """Relative cost of a case (pixels rendered per frame: the crop's area), for ordering
    the longest cases first; 0 for the optics path or a case that cannot be built."""
    if spec.kind == "optics":
        return 0.0
    try:
        p = optics_scores(case_scene(base, spec, params))
    except (TwinError, ValueError, ArithmeticError):  # it fails, recorded, when it runs
        return 0.0
    return (p["apparent_diameter_px"] + 24.0) ** 2


def run_case(base: Scene, spec: SweepSpec, params: dict[str, float], seed: int) -> dict:
    """Scores of one case (a dict of floats; see :data:`twin.sweep.spec.SCORES`)."""
    from twin.optics.view import camera_model
    from twin.validate.virtual import measure_positions

    scene = case_scene(base, spec, params)
    amp = params.get("amplitude_m", spec.amplitude_m)
    motion = case_motion_m(amp, spec.frames)
    out = optics_scores(scene, motion)
    if spec.kind == "optics":
        return out
    mk = scene.markers[0]
    vt = measure_positions(
        _mitsuba(), scene, mk, motion, spp=spec.spp, threshold_dn=spec.threshold, seed=seed
    )
    sf = float(camera_model(scene, calculated=True).scaling_factor(mk.position_m, [0, 1, 0]))
    true = motion[:, 1] - motion[0, 1]
    err = -(vt.tracked_px[:, 1] - vt.tracked_px[0, 1]) * sf - true  # image v points down
    werr = -(vt.weighted_px[:, 1] - vt.weighted_px[0, 1]) * sf - true
    peak = float(np.max(vt.peak_dn))
    # a case whose image reaches the sensor's saturation level is not scored: its error
    # figures would describe clipped images (NaN: null in the results, "saturated" on the
    # accuracy map), and `saturated` says why
    hot = peak >= scene.sensor.saturation_dn
    nan = float("nan")
    out.update(
        diameter_px=float(np.nanmean(vt.diameter_px)),
        peak_dn=peak,
        saturated=float(hot),
        rmse_mm=nan if hot else float(np.sqrt(np.nanmean(err**2)) * 1e3),
        rmse_px=nan if hot else float(np.sqrt(np.nanmean(err**2)) / sf),
        bias_mm=nan if hot else float(np.nanmean(err) * 1e3),
        max_error_mm=nan if hot else float(np.nanmax(np.abs(err)) * 1e3),
        weighted_rmse_mm=nan if hot else float(np.sqrt(np.nanmean(werr**2)) * 1e3),
    )
    return out


__all__ = ["OPTICS_SCORES", "case_cost", "case_scene", "optics_scores", "run_case"]
