"""Tracked displacements against the ground truth: RMSE, maximum error, bias, noise."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from twin.optics.layout import SceneLayout
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth
from twin.tracking.centroid import flag_summary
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

    The error figures are ``None`` when no frame has a valid sample (``frames == 0``), or
    fewer than :data:`MIN_SCORED_FRACTION` of the record (a figure from the part that
    survived is not the record's): there is no number without data; ``reason`` then says
    why ("saturated in 2,400 of 2,400 frames", "valid in only 300 of 2,400 frames: …").
    A fiducial whose motion is subtracted from the others [Eq. (4.1)] is the reference:
    its error figures are ``None`` too (they would be 0 by construction) and ``role`` is
    ``"reference"``.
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
    reason: str | None = None
    role: str = "measured"

    @property
    def measured(self) -> bool:
        """Whether the axis has error figures."""
        return self.rmse_mm is not None

    def to_dict(self) -> dict:
        """Plain mapping for JSON."""
        return asdict(self)


#: Fewest valid frames, as a fraction of the record, for an axis to be scored: the figures
#: of a record most of which was lost would describe the frames that survived.
MIN_SCORED_FRACTION = 0.5


def score_tracks(
    tracks: Tracks,
    d_m: np.ndarray,
    gt: GroundTruth,
    scene: Scene,
    *,
    reference: int | None = None,
    layout: SceneLayout | None = None,
) -> list[AxisScore]:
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
    reference : int, optional
        The fiducial whose image motion was subtracted [Eq. (4.1)]: scored as the reference.
    layout : SceneLayout, optional
        The scene's optical layout where the caller has it.

    Returns
    -------
    list of AxisScore
        In mm and px (through each marker's image scale), over the frames with a valid
        centroid.
    """
    from twin.tracking.convert import pixel_to_world

    mats = pixel_to_world(scene, layout=layout)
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
            if mid == reference:
                rows.append(_reference_axis(int(mid), axis, len(err)))
                continue
            e = err[good] * 1e3
            why = None
            if not e.size:
                why = "no valid sample: " + flag_summary(tracks.flags[:, j])
            elif e.size < MIN_SCORED_FRACTION * len(err):
                # no figure from the part of a record that survived
                why = f"valid in only {e.size:,} of {len(err):,} frames: " + flag_summary(
                    tracks.flags[:, j]
                )
                e = e[:0]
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
                    reason=why,
                )
            )
    return rows


def _reference_axis(marker: int, axis: str, frames: int) -> AxisScore:
    return AxisScore(
        marker=marker,
        axis=axis,
        frames=frames,
        flagged=0,
        rmse_mm=None,
        max_error_mm=None,
        bias_mm=None,
        noise_mm=None,
        true_peak_mm=None,
        rmse_px=None,
        reason="reference: its image motion is subtracted from every marker [Eq. (4.1)]",
        role="reference",
    )


def unscored_problems(scores: list[AxisScore]) -> list[str]:
    """One sentence per marker with a measured axis left without data (the reason
    included): what ``summary.json``'s ``problems`` lists instead of an RMSE."""
    by_marker: dict[int, list[AxisScore]] = {}
    for s in scores:
        if s.role == "measured" and not s.measured:
            by_marker.setdefault(s.marker, []).append(s)
    return [
        f"marker {mid} {' and '.join(s.axis for s in rows)}: {rows[0].reason}; no score"
        for mid, rows in by_marker.items()
    ]
