"""A dataset's ground truth as labelled arrays (xarray) and as a flat table.

Every quantity is given at each frame's *mid-exposure* time ``t_k + exposure / 2``, the
instant whose position the centroid of an exposure-averaged image measures; the frame's
start time is kept beside it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from twin.optics.mirrors import unfold_points
from twin.optics.view import camera_model, mirror_chain
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth

if TYPE_CHECKING:
    import pyarrow as pa
    import xarray as xr


def _interp_rows(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (T, ...) from times ``t`` to ``t_new``."""
    flat = values.reshape(len(t), -1)
    out = np.empty((len(t_new), flat.shape[1]))
    for c in range(flat.shape[1]):
        out[:, c] = np.interp(t_new, t, flat[:, c])
    return out.reshape((len(t_new), *values.shape[1:]))


def truth_arrays(gt: GroundTruth, scene: Scene, frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-frame ground truth of the frames written, as plain arrays.

    Parameters
    ----------
    gt : GroundTruth
        The simulated record.
    scene : Scene
        For the exposure (mid-exposure times) and the projection.
    frames : (F,) ndarray
        Frame indices.

    Returns
    -------
    dict
        ``frame`` (F,), ``frame_start_s`` (F,), ``time_s`` (F,) mid-exposure,
        ``position_m`` (F, M, 3) world positions, ``displacement_mm`` (F, M, 3),
        ``sensor_pixel_px`` (F, M, 2) projected marker centres on the full sensor (through
        the marker's mirrors), ``pixel_px`` the same in the frame files' coordinates (the
        sensor ROI; origin at the centre of the top-left pixel), ``modal_coordinate`` (F, n).
    """
    frames = np.asarray(frames, int)
    start = gt.times_s[frames]
    mid = start + scene.camera.exposure_s / 2
    disp = _interp_rows(mid, gt.times_s, gt.marker_displacement_m)
    pos = gt.marker_rest_m[None] + disp
    cam = camera_model(scene)
    pixel = np.empty((len(frames), len(scene.markers), 2))
    for j, mk in enumerate(scene.markers):
        pixel[:, j] = cam.project(unfold_points(pos[:, j], mirror_chain(scene, mk)))
    return {
        "frame": frames,
        "frame_start_s": start,
        "time_s": mid,
        "position_m": pos,
        "displacement_mm": disp * 1e3,
        "sensor_pixel_px": pixel,
        "pixel_px": pixel - np.asarray(scene.sensor.roi_box[:2], float),
        "modal_coordinate": _interp_rows(mid, gt.times_s, gt.modal_coordinates),
    }


def truth_dataset(gt: GroundTruth, scene: Scene, a: dict[str, np.ndarray]) -> xr.Dataset:
    """The ground truth as an :class:`xarray.Dataset`.

    Parameters
    ----------
    gt : GroundTruth
        For the modes' frequencies, kinds and damping.
    scene : Scene
        For names and attributes.
    a : dict
        From :func:`truth_arrays`.

    Returns
    -------
    xarray.Dataset
        Dims ``frame``, ``marker``, ``xyz``, ``uv``, ``mode``; SI units in ``units``.
    """
    import xarray as xr

    fixed = {
        "frame_start_s": (("frame",), a["frame_start_s"], {"units": "s"}),
        "time_s": (("frame",), a["time_s"], {"units": "s", "meaning": "mid-exposure time"}),
        "position_m": (("frame", "marker", "xyz"), a["position_m"], {"units": "m"}),
        "rest_position_m": (("marker", "xyz"), gt.marker_rest_m, {"units": "m"}),
        "displacement_mm": (("frame", "marker", "xyz"), a["displacement_mm"], {"units": "mm"}),
        "pixel_px": (
            ("frame", "marker", "uv"),
            a["pixel_px"],
            {"units": "px", "meaning": "projected centre in the frame image (ROI) coordinates"},
        ),
        "sensor_pixel_px": (
            ("frame", "marker", "uv"),
            a["sensor_pixel_px"],
            {"units": "px", "meaning": "projected centre on the full sensor"},
        ),
        "modal_coordinate": (("frame", "mode"), a["modal_coordinate"], {"units": "1"}),
        "frequency_hz": (("mode",), np.asarray(gt.frequencies_hz, float), {"units": "Hz"}),
        "damping_ratio": (("mode",), np.asarray(gt.damping_ratios, float), {"units": "1"}),
    }
    data_vars = {k: xr.Variable(d, v, attrs=at) for k, (d, v, at) in fixed.items()}
    coords = {
        "frame": ("frame", a["frame"].astype(np.int32)),
        "marker": ("marker", np.asarray(gt.marker_ids, np.int32)),
        "xyz": ("xyz", np.array(["x", "y", "z"])),
        "uv": ("uv", np.array(["u", "v"])),
        "mode": ("mode", np.arange(1, len(gt.frequencies_hz) + 1, dtype=np.int32)),
        "mode_kind": ("mode", np.array(gt.kinds, dtype=str)),
    }
    return xr.Dataset(
        data_vars,
        coords=coords,
        attrs={
            "scene": scene.name,
            "frame_rate_hz": scene.camera.frame_rate_hz,
            "exposure_s": scene.camera.exposure_s,
            "roi_px": list(scene.sensor.roi_box),
            "axes": "world x lateral (+x left seen from the camera), y up, z along the bridge",
        },
    )


def truth_table(gt: GroundTruth, a: dict[str, np.ndarray]) -> pa.Table:
    """The ground truth as one flat table, a row per frame and marker.

    Parameters
    ----------
    gt : GroundTruth
        For the marker ids.
    a : dict
        From :func:`truth_arrays`.

    Returns
    -------
    pyarrow.Table
    """
    import pyarrow as pa

    f, m = a["position_m"].shape[:2]
    cols = {
        "frame": np.repeat(a["frame"], m),
        "time_s": np.repeat(a["time_s"], m),
        "marker": np.tile(np.asarray(gt.marker_ids, int), f),
    }
    for i, ax in enumerate("xyz"):
        cols[f"{ax}_m"] = a["position_m"][..., i].ravel()
    for i, ax in enumerate("xyz"):
        cols[f"d{ax}_mm"] = a["displacement_mm"][..., i].ravel()
    for i, ax in enumerate("uv"):
        cols[f"{ax}_px"] = a["pixel_px"][..., i].ravel()
    return pa.table(cols)
