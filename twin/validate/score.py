"""Tracked displacements against the ground truth: RMSE, maximum error, bias, noise."""

from __future__ import annotations

import numpy as np

from twin.scene.models import Scene
from twin.structure.truth import GroundTruth
from twin.tracking.tracks import AXES, Tracks


def truth_at_frames(gt: GroundTruth, scene: Scene, frame_index: np.ndarray) -> np.ndarray:
    """True (x, y) displacement (T, M, 2) in metres at the middle of each frame's exposure
    (what a centroid of the exposure-averaged image measures)."""
    t = gt.times_s[frame_index] + scene.camera.exposure_s / 2
    d = gt.marker_displacement_m[..., :2]
    out = np.empty((len(t), d.shape[1], 2))
    for m in range(d.shape[1]):
        for a in range(2):
            out[:, m, a] = np.interp(t, gt.times_s, d[:, m, a])
    return out


def score_tracks(tracks: Tracks, d_m: np.ndarray, gt: GroundTruth, scene: Scene) -> list[dict]:
    """Per marker and axis: RMSE, max |error|, bias (mean error) and noise (std), in mm and
    px (through each marker's image scale), over the frames with a valid centroid."""
    from twin.tracking.convert import pixel_to_world

    mats = pixel_to_world(scene)
    index = {m.id: i for i, m in enumerate(scene.markers)}
    px_per_m = np.stack(
        [np.linalg.norm(np.linalg.inv(mats[index[mid]]), axis=0) for mid in tracks.marker_ids]
    )
    truth = truth_at_frames(gt, scene, tracks.frame_index)
    ids = list(gt.marker_ids)
    rows = []
    for j, mid in enumerate(tracks.marker_ids):
        g = ids.index(mid)
        for a, axis in enumerate(AXES):
            err = d_m[:, j, a] - truth[:, g, a]
            good = np.isfinite(err)
            e = err[good] * 1e3
            row = {
                "marker": int(mid),
                "axis": axis,
                "frames": int(good.sum()),
                "flagged": int((~good).sum()),
            }
            if e.size:
                row.update(
                    rmse_mm=float(np.sqrt(np.mean(e**2))),
                    max_error_mm=float(np.abs(e).max()),
                    bias_mm=float(e.mean()),
                    noise_mm=float(e.std()),
                    true_peak_mm=float(np.abs(truth[:, g, a]).max() * 1e3),
                )
                row["rmse_px"] = row["rmse_mm"] * 1e-3 * float(px_per_m[j, a])
            else:
                row.update(
                    rmse_mm=None,
                    max_error_mm=None,
                    bias_mm=None,
                    noise_mm=None,
                    true_peak_mm=None,
                    rmse_px=None,
                )
            rows.append(row)
    return rows
