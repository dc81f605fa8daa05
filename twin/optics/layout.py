"""Per-marker optics layout of a scene: path length, blur, size, scaling, overlaps."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from twin.optics.camera import CameraModel
from twin.optics.dof import apparent_diameter, blur_diameter, depth_of_field, images_overlap
from twin.optics.mirrors import PlaneMirror, trace_through, unfold_points, unfold_vectors
from twin.optics.scaling import perpendicular_scaling_factor, slant_cosine
from twin.optics.view import camera_model, mirror_chain
from twin.scene.models import Scene

LATERAL = np.array([1.0, 0.0, 0.0])
VERTICAL = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class MarkerLayout:
    """What the camera will see of one marker at rest."""

    id: int
    side: str
    view: str
    optical_path_m: float
    blur_px: float
    apparent_diameter_px: float
    u_px: float
    v_px: float
    in_roi: bool
    sf_lateral_mm_per_px: float
    sf_vertical_mm_per_px: float
    sf_lateral_projection_mm_per_px: float
    sf_vertical_projection_mm_per_px: float
    scale_model: str
    in_depth_of_field: bool
    mirrors_hit: bool
    overlaps: tuple[int, ...]

    def as_dict(self) -> dict:
        d = asdict(self)
        d["overlaps"] = list(self.overlaps)
        return d


@dataclass(frozen=True)
class SceneLayout:
    """The layout of every marker plus the scene-wide depth of field: the one optical
    layout of a run, computed once (:func:`scene_layout`) and passed down to the checks,
    the brightness, the renderer, the ROIs and the pixel → mm conversion.

    ``thin_lens_ratio`` is v/f = D/(D − f): how much larger a Gaussian thin lens focused at D
    draws the image than the thesis's pinhole scale f/d. ``camera`` is how the lens images
    (a real prescription's traced scale), ``user_camera`` how its user converts pixels to
    millimetres (the scale model's formula; the same object for an ideal lens), ``chains``
    each marker's mirrors in order from the camera.
    """

    near_m: float
    far_m: float
    depth_m: float
    permissible_blur_px: float
    scale_model: str
    thin_lens_ratio: float
    markers: tuple[MarkerLayout, ...]
    camera: CameraModel
    user_camera: CameraModel
    chains: tuple[tuple[PlaneMirror, ...], ...]

    def marker(self, marker_id: int) -> MarkerLayout:
        """The layout of the marker with that id."""
        return next(m for m in self.markers if m.id == marker_id)


def _marker_row(
    scene: Scene,
    mk,
    chain: tuple[PlaneMirror, ...],
    cam: CameraModel,
    dof: tuple[float, float],
) -> dict:
    """One marker's :class:`MarkerLayout` fields (all but its overlaps)."""
    lens, pitch, model = scene.lens, scene.sensor.pixel_pitch_m, scene.lens.scale_model
    u0, v0, w, h = scene.sensor.roi_box
    virtual = unfold_points(mk.position_m, chain)
    trace = trace_through(cam.position_m, mk.position_m, chain)
    sight = virtual - np.asarray(cam.position_m)
    dist = float(np.linalg.norm(sight))
    f, n, focus = lens.focal_length_m, lens.f_number, lens.focus_distance_m
    c = float(perpendicular_scaling_factor(dist, f, pitch, focus_distance_m=focus, model=model))
    ax_l = unfold_vectors(LATERAL, chain)
    ax_v = unfold_vectors(VERTICAL, chain)
    uv = cam.project(virtual)
    blur = float(blur_diameter(dist, f, n, focus))
    phi = float(apparent_diameter(dist, mk.diameter_m, f, n, focus, scale_model=model))
    return dict(
        id=mk.id,
        side=mk.side,
        view=" → ".join(mk.view) if mk.view else "direct",
        optical_path_m=dist,
        blur_px=blur / pitch,
        apparent_diameter_px=phi / pitch,
        u_px=float(uv[0]),
        v_px=float(uv[1]),
        in_roi=bool(u0 <= uv[0] <= u0 + w - 1 and v0 <= uv[1] <= v0 + h - 1),
        sf_lateral_mm_per_px=1e3 * c / float(slant_cosine(sight, ax_l)),
        sf_vertical_mm_per_px=1e3 * c / float(slant_cosine(sight, ax_v)),
        sf_lateral_projection_mm_per_px=1e3 * float(cam.scaling_factor(virtual, ax_l)),
        sf_vertical_projection_mm_per_px=1e3 * float(cam.scaling_factor(virtual, ax_v)),
        scale_model=model,
        in_depth_of_field=bool(dof[0] <= dist <= dof[1]),
        mirrors_hit=trace.ok,
    )


def scene_layout(scene: Scene) -> SceneLayout:
    """Compute :class:`MarkerLayout` for every marker of ``scene``.

    Blur is Eq. (3.4) and the apparent diameter Eq. (3.5) at the optical path length
    (through any mirrors). Scaling factors follow Eqs. (2.6)–(2.8) along the unfolded line
    of sight (displacement axes mirrored with the marker); the ``*_projection_*`` factors
    are the exact ones of the camera's projection (inverse Jacobian), so the difference
    shows the error of the thesis's formula. Overlaps use Eq. (3.6) in pixels.
    """
    lens, sensor = scene.lens, scene.sensor
    pitch = sensor.pixel_pitch_m
    model = lens.scale_model
    cam = camera_model(scene)
    user = cam if scene.lens.prescription == "ideal" else camera_model(scene, calculated=True)
    chains = tuple(tuple(mirror_chain(scene, mk)) for mk in scene.markers)
    near, far, depth = depth_of_field(
        lens.focal_length_m, lens.f_number, lens.focus_distance_m, lens.permissible_blur_px * pitch
    )
    rows = [
        _marker_row(scene, mk, chain, cam, (near, far))
        for mk, chain in zip(scene.markers, chains, strict=True)
    ]
    uvs = np.array([[r["u_px"], r["v_px"]] for r in rows])
    diams = np.array([r["apparent_diameter_px"] for r in rows])
    clash = images_overlap(uvs[:, None, :], uvs[None, :, :], diams[:, None], diams[None, :])
    np.fill_diagonal(clash, False)
    markers = tuple(
        MarkerLayout(**r, overlaps=tuple(int(rows[j]["id"]) for j in np.flatnonzero(clash[i])))
        for i, r in enumerate(rows)
    )
    ratio = lens.focus_distance_m / (lens.focus_distance_m - lens.focal_length_m)
    return SceneLayout(
        float(near),
        float(far),
        float(depth),
        lens.permissible_blur_px,
        model,
        ratio,
        markers,
        cam,
        user,
        chains,
    )
