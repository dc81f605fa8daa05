"""The tracking windows a run will use, and whether they can work: one model for the plan
and the run.

A binarised-moment tracker measures each marker inside its window (ROI): the predicted
image [Eq. (3.5)] plus a margin of :data:`twin.tracking.rois.ROI_MARGIN_PX` and the largest
image motion the scene's load produces (the FE response of the record, projected through
each marker's scaling factors, plus the camera's sway). The planner, ``twin run``'s refusal
and the report's rows all take these windows from :func:`tracking_windows` — the tracker's
own :func:`twin.tracking.rois.rois_from_scene` — and judge them by :func:`window_findings`:

- another marker's image (moved by its own largest motion) reaching into a window puts its
  light on the window's border: every sample is flagged ``at_roi_edge``;
- a window that would reach beyond the sensor's ROI is shifted inside it, and the marker
  can then leave it.
"""

from __future__ import annotations

import numpy as np

from twin.optics.layout import SceneLayout
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth
from twin.tracking.rois import ROI_MARGIN_PX, Roi, rois_from_scene
from twin.tracking.track import tracked_by_dic


def record_motion_px(
    scene: Scene, layout: SceneLayout, gt: GroundTruth | None = None
) -> np.ndarray:
    """Each marker's largest image motion over the record (px): its largest lateral and
    vertical displacement (of ``gt``, else of the scene's load simulated here) over the
    exact projection's scaling factors, the larger of the two, plus the camera's sway
    (amplitude × focal length in px)."""
    peak = peak_displacement_m(scene) if gt is None else _peak(gt)
    sway = max(abs(a) for a in scene.camera.sway_amplitude_rad) * layout.camera.focal_px
    out = []
    for j, m in enumerate(layout.markers):
        u = peak[j, 0] / (m.sf_lateral_projection_mm_per_px * 1e-3)
        v = peak[j, 1] / (m.sf_vertical_projection_mm_per_px * 1e-3)
        out.append(float(max(u, v)) + sway)
    return np.array(out)


def _peak(gt: GroundTruth) -> np.ndarray:
    d = gt.marker_displacement_m[..., :2]
    return np.abs(d).max(axis=0) if len(d) else np.zeros(d.shape[1:])


#: Frames of the record's motion kept per marker, evenly spaced in time (what the pixel
#: locking samples at the scene's own placement: 24 left a two-girder traffic record's
#: locking 0.64–1.74× its run's, 96 0.58–1.77× with 3 more of 28 axes within 0.67–1.5×).
MOTION_SAMPLES = 96
#: Peaks and quantiles of the displacements already simulated, by the scene parts that
#: decide them.
_MOTIONS: dict[str, tuple[np.ndarray, np.ndarray]] = {}


def _record_motion(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(peak (markers, 2), samples (S, markers, 2)) of every marker's lateral and
    vertical displacement over the scene's record, from its FE response (zeros for a
    scene without a structure). Computed once per structure, load, camera and markers
    (their jig offsets aside): the planner's candidates (lenses, stops, offsets) share it."""
    m = len(scene.markers)
    if scene.structure is None:
        return np.zeros((m, 2)), np.zeros((1, m, 2))
    from twin.structure.simulate import simulate

    # a jig offset moves a marker rigidly with its node: its motion does not change
    parts = (scene.structure, scene.load, scene.camera)
    key = "|".join("-" if p is None else p.model_dump_json() for p in parts) + "|".join(
        mk.model_copy(update={"jig_offset_m": (0.0, 0.0, 0.0)}).model_dump_json()
        for mk in scene.markers
    )
    if key not in _MOTIONS:
        if len(_MOTIONS) >= 32:
            _MOTIONS.clear()
        gt = simulate(scene)[0]
        d = gt.marker_displacement_m[..., :2]
        pick = np.linspace(0, len(d) - 1, MOTION_SAMPLES).round().astype(int)
        q = d[pick] if len(d) else np.zeros((1, m, 2))
        _MOTIONS[key] = (_peak(gt), q)
    peak, q = _MOTIONS[key]
    return peak.copy(), q.copy()


def peak_displacement_m(scene: Scene) -> np.ndarray:
    """(markers, 2) largest |lateral| and |vertical| displacement of every marker over the
    scene's record (:func:`_record_motion`)."""
    return _record_motion(scene)[0]


def motion_samples_px(
    scene: Scene, layout: SceneLayout, displacement_m: np.ndarray | None = None
) -> np.ndarray:
    """(S, markers, 2) every marker's image motion along (u, v) at :data:`MOTION_SAMPLES`
    instants evenly spread over the record (or at the given ``displacement_m`` samples,
    (S, markers, 2) lateral and vertical metres): the displacement over the exact
    projection's scaling factors (up in the world is up the image: −v)."""
    q = _record_motion(scene)[1] if displacement_m is None else np.asarray(displacement_m)
    sf = np.array(
        [
            [m.sf_lateral_projection_mm_per_px, -m.sf_vertical_projection_mm_per_px]
            for m in layout.markers
        ]
    )
    return q / (sf[None] * 1e-3)


def tracking_windows(scene: Scene, layout: SceneLayout, motion_px: np.ndarray | None) -> list[Roi]:
    """The windows the run tracks in: sized for the record's motion where centroids are
    measured; DIC (printed targets) keeps its subsets (its search follows the motion)."""
    grow = None if tracked_by_dic(scene) else motion_px
    return rois_from_scene(scene, layout=layout, motion_px=grow)


def window_findings(
    scene: Scene, layout: SceneLayout, motion_px: np.ndarray | None
) -> list[tuple[str, str]]:
    """("tracking windows", sentence) for each window another marker's image reaches into
    and each window the sensor's ROI cuts, each with its fix."""
    motion = np.zeros(len(layout.markers)) if motion_px is None else np.asarray(motion_px)
    rois = tracking_windows(scene, layout, motion)
    u0, v0, *_ = scene.sensor.roi_box
    found = []
    intrusions = {(i, j): depth for i, j, depth in window_intrusions(scene, layout, motion)}
    for i, (roi, mi) in enumerate(zip(rois, layout.markers, strict=True)):
        for j, mj in enumerate(layout.markers):
            if (i, j) in intrusions:
                reach = mj.apparent_diameter_px / 2 + motion[j]
                gap = reach - intrusions[i, j]
                sf = min(mi.sf_lateral_mm_per_px, mj.sf_lateral_mm_per_px)
                found.append(
                    (
                        "tracking windows",
                        f"the image of marker {mj.id} (moving up to {motion[j]:.1f} px) reaches "
                        f"{reach - gap:.0f} px into marker {mi.id}'s tracking window "
                        f"({roi.width} px: the image + {ROI_MARGIN_PX} px + its own motion on "
                        "each side): every sample would be flagged at_roi_edge — offset one "
                        f"of them laterally by at least {(reach - gap) * sf:.0f} mm "
                        "(jig_offset_m), use smaller markers, or a longer lens",
                    )
                )
        # the sensor's edges shift a window inside the ROI: does the image, moved by its
        # largest motion, still stay off the window's border?
        cu, cv = mi.u_px - u0, mi.v_px - v0
        inside = min(cu - roi.x0, roi.x0 + roi.width - 1 - cu, cv - roi.y0)
        inside = min(inside, roi.y0 + roi.height - 1 - cv)
        short = mi.apparent_diameter_px / 2 + motion[i] + 1 - inside
        if short > 0:
            found.append(
                (
                    "tracking windows",
                    f"marker {mi.id}'s image (moving up to {motion[i]:.1f} px) comes within "
                    f"{short:.0f} px of the sensor ROI's edge, where its window is cut: aim the "
                    "camera (camera.look_at_m) at it or enlarge sensor.roi",
                )
            )
    return found


def window_intrusions(
    scene: Scene, layout: SceneLayout, motion_px: np.ndarray | None
) -> list[tuple[int, int, float]]:
    """(i, j, px) for every marker j whose image, moved by its largest motion, reaches px
    into marker i's tracking window (scene marker order)."""
    motion = np.zeros(len(layout.markers)) if motion_px is None else np.asarray(motion_px)
    rois = tracking_windows(scene, layout, motion)
    u0, v0, *_ = scene.sensor.roi_box
    out = []
    for i, roi in enumerate(rois):
        for j, mj in enumerate(layout.markers):
            if i != j:
                reach = mj.apparent_diameter_px / 2 + motion[j]
                gap = _disk_box_gap(mj.u_px - u0, mj.v_px - v0, roi)
                if gap < reach:
                    out.append((i, j, float(reach - gap)))
    return out


def _disk_box_gap(cx: float, cy: float, roi: Roi) -> float:
    """Distance (px) from a point to the nearest pixel edge of a window (0 inside it)."""
    dx = max(roi.x0 - 0.5 - cx, 0.0, cx - (roi.x0 + roi.width - 0.5))
    dy = max(roi.y0 - 0.5 - cy, 0.0, cy - (roi.y0 + roi.height - 0.5))
    return float(np.hypot(dx, dy))
