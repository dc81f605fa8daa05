"""Pixels → millimetres: per-marker conversion, rest positions, fiducial compensation."""

from __future__ import annotations

import numpy as np

from twin.optics.layout import SceneLayout, scene_layout
from twin.optics.mirrors import unfold_points, unfold_vectors
from twin.optics.scaling import ScaleLookup
from twin.scene.models import Scene
from twin.tracking.tracks import Tracks


def pixel_to_world(scene: Scene, *, layout: SceneLayout | None = None) -> np.ndarray:
    """(M, 2, 2) matrices taking an image displacement (Δu, Δv) in px to the marker's
    lateral and vertical displacement (Δx, Δy) in metres.

    The inverse of the projection Jacobian restricted to world x and y, taken through the
    marker's mirrors: the exact, signed generalisation of the scaling factors of
    Eqs. (2.6)–(2.8) (which it equals for a camera aimed at the marker), assuming no motion
    along the bridge axis as the thesis does. ``layout``: the scene's optical layout
    where the caller has it.
    """
    lay = layout or scene_layout(scene)
    cam = lay.user_camera  # as the user converts, not as the lens images
    out = []
    for mk, chain in zip(scene.markers, lay.chains, strict=True):
        virt = unfold_points(mk.position_m, chain)
        jac = cam.jacobian(virt) @ unfold_vectors(np.eye(3), chain).T  # d(uv)/d(real xyz)
        out.append(np.linalg.inv(jac[:, :2]))
    return np.array(out)


def rest_position(values: np.ndarray, frames: slice = slice(0, 1)) -> np.ndarray:
    """Rest position per marker: the mean over ``frames`` (default t = 0, just before the
    tap as in Fig. 3.15), ignoring NaN; a marker with no valid sample there (lost or
    saturated in those frames) is at rest where it is first seen after them — one bad
    frame must not take the whole record's displacements with it."""
    sel = values[frames]
    count = np.isfinite(sel).sum(axis=0)
    total = np.nansum(sel, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rest = np.where(count > 0, total / count, np.nan)
    for idx in zip(*np.nonzero(~np.isfinite(rest)), strict=True):
        col = values[(slice(None), *idx)]
        seen = np.flatnonzero(np.isfinite(col))
        if seen.size:
            rest[idx] = col[seen[0]]
    return rest


def quiet_frames(scene: Scene) -> slice:
    """The frames before the load acts, whose mean is the rest position: those whose
    exposure ends before a tap, or before the first vehicle sets off (a rest position from
    one frame would carry that frame's noise into every sample); frame 0 alone for ambient
    loads (which act from the start) or traffic from the first instant."""
    load = scene.load
    if load is None or load.kind not in ("tap", "traffic"):
        return slice(0, 1)
    fps, exposure = scene.camera.frame_rate_hz, scene.camera.exposure_s
    if load.kind == "tap":
        start = load.tap_time_s
    else:
        start = min((v.entry_time_s for v in load.vehicles), default=0.0)
    return slice(0, max(1, int(np.floor((start - exposure) * fps))))


def lookup_conversion(scene: Scene, *, layout: SceneLayout | None = None) -> np.ndarray:
    """(M, 2, 2) diagonal conversions of Eq. (3.12): (X, Y) = s(D_i)·(x, y), with s(D) the
    linear look-up table fitted to the markers' scaling factors against optical path and
    the signs of each marker's image axes (mirrored markers flip the lateral one)."""
    full = layout or scene_layout(scene)
    lay = full.markers
    lut = ScaleLookup.from_points(
        [m.optical_path_m for m in lay], [m.sf_vertical_mm_per_px * 1e-3 for m in lay]
    )
    signs = np.sign(np.diagonal(pixel_to_world(scene, layout=full), axis1=1, axis2=2))
    s = lut([m.optical_path_m for m in lay])
    return np.array([np.diag(sg * si) for sg, si in zip(signs, s, strict=True)])


def displacements_m(
    tracks: Tracks,
    scene: Scene,
    *,
    rest_frames: slice | None = None,
    fiducial: int | None = None,
    scaling: str = "projection",
    layout: SceneLayout | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel and world displacements of every marker from its rest position.

    Parameters
    ----------
    tracks : Tracks
        Centroids.
    scene : Scene
        For each marker's projection (scaling factors).
    rest_frames : slice, optional
        Frames averaged for the rest position (default :func:`quiet_frames`: those
        before the tap).
    fiducial : int, optional
        A marker id on an abutment: its image motion is subtracted from every marker's
        before conversion — camera ego-motion compensation, Eq. (4.1).
    scaling : {"projection", "lut"}
        The exact inverse Jacobian per marker, or the thesis's look-up table s(D),
        Eq. (3.12).
    layout : SceneLayout, optional
        The scene's optical layout where the caller has it.

    Returns
    -------
    d_px : (T, M, 2) ndarray
        (Δu, Δv) in pixels.
    d_m : (T, M, 2) ndarray
        (Δx lateral, Δy vertical) in metres.
    """
    uv = np.stack([tracks.x_px, tracks.y_px], axis=-1)
    rest = quiet_frames(scene) if rest_frames is None else rest_frames
    d_px = uv - rest_position(uv, rest)[None]
    if fiducial is not None:
        j = int(np.flatnonzero(tracks.marker_ids == fiducial)[0])
        d_px = d_px - d_px[:, j : j + 1]
    if scaling not in ("projection", "lut"):
        raise ValueError(f"unknown scaling {scaling!r} (use 'projection' or 'lut')")
    conversion = pixel_to_world if scaling == "projection" else lookup_conversion
    mats = conversion(scene, layout=layout)
    order = [
        next(i for i, m in enumerate(scene.markers) if m.id == mid) for mid in tracks.marker_ids
    ]
    d_m = np.einsum("mij,tmj->tmi", mats[order], d_px)
    return d_px, d_m
