"""Tracked displacements against the ground truth: RMSE, maximum error, bias, noise."""

from __future__ import annotations

from dataclasses import asdict, dataclass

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


@dataclass(frozen=True)
class AxisScore:
    """Tracked against true displacement of one marker axis.

    The error figures are ``None`` when no frame has a valid sample (``frames == 0``):
    there is no number without data.
    """

    marker: int
    axis: str
    frames: int
    flagged: int
    rmse_mm: float | None
    max_error_mm: float | None
    bias_mm: float | None
    noise_mm: float | None
    true_peak_mm: float | None
    rmse_px: float | None

    def to_dict(self) -> dict:
        """Plain mapping for JSON."""
        return asdict(self)


def score_tracks(tracks: Tracks, d_m: np.ndarray, gt: GroundTruth, scene: Scene) -> list[AxisScore]:
    """Per marker and axis: RMSE, max |error|, bias (mean error) and noise (std).

    Parameters
    ----------
    tracks : Tracks
        Tracked centroids (for the frame indices and marker order).
    d_m : (T, M, 2) ndarray
        Tracked displacements in metres (NaN where flagged).
    gt : GroundTruth
        The record that produced the frames.
    scene : Scene
        For the exposure (truth at mid-exposure) and the image scale (errors in px).

    Returns
    -------
    list of AxisScore
        In mm and px (through each marker's image scale), over the frames with a valid
        centroid.
    """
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
            rmse = float(np.sqrt(np.mean(e**2))) if e.size else None
            rows.append(
                AxisScore(
                    marker=int(mid),
                    axis=axis,
                    frames=int(good.sum()),
                    flagged=int((~good).sum()),
                    rmse_mm=rmse,
                    max_error_mm=float(np.abs(e).max()) if e.size else None,
                    bias_mm=float(e.mean()) if e.size else None,
                    noise_mm=float(e.std()) if e.size else None,
                    true_peak_mm=float(np.abs(truth[:, g, a]).max() * 1e3) if e.size else None,
                    rmse_px=rmse * 1e-3 * float(px_per_m[j, a]) if e.size else None,
                )
            )
    return rows
