"""Figures of the scores: tracked against true displacement."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.fileio import save_figure
from twin.scene.models import Scene
from twin.structure.truth import GroundTruth
from twin.tracking.tracks import AXES, Tracks
from twin.validate.score import AxisScore, truth_at_frames


def plot_tracked_vs_true(
    path: Path,
    tracks: Tracks,
    d_m: np.ndarray,
    gt: GroundTruth,
    scene: Scene,
    rows: list[AxisScore],
    *,
    marker: int | None = None,
) -> None:
    """A marker's tracked displacement against the truth (both axes) and its error.

    ``marker`` defaults to the most moving one; the main job also draws the worst-scored.
    """
    from matplotlib.figure import Figure

    truth = truth_at_frames(gt, scene, tracks.frame_index)
    t = tracks.frame_index / scene.camera.frame_rate_hz
    moving = [r for r in rows if r.axis == "vertical" and r.true_peak_mm]
    if marker is None:
        marker = max(moving, key=lambda r: r.true_peak_mm).marker if moving else None
    pick = int(tracks.marker_ids[0] if marker is None else marker)
    j = int(np.flatnonzero(tracks.marker_ids == pick)[0])
    g = list(gt.marker_ids).index(pick)
    score = {r.axis: r for r in rows if r.marker == pick}
    fig = Figure(figsize=(9, 6.5))
    axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"height_ratios": [2, 2, 1.4]})
    for a, ax in enumerate(axes[:2]):
        ax.plot(t, truth[:, g, a] * 1e3, "k-", lw=1, label="true (mid-exposure)")
        ax.plot(t, d_m[:, j, a] * 1e3, "C0.", ms=2, label="tracked")
        ax.set_ylabel(f"{AXES[a]} (mm)")
        axes[2].plot(
            t, (d_m[:, j, a] - truth[:, g, a]) * 1e6, lw=0.6, label=_error_label(score, AXES[a])
        )
    axes[0].set_title(f"Marker {pick}: tracked against true displacement, and the error")
    axes[0].legend(fontsize=8, loc="upper right")
    axes[2].set_ylabel("error (µm)")
    axes[2].legend(fontsize=7, loc="upper right")
    axes[2].set_xlabel("time (s)")
    save_figure(fig, path)


def _error_label(score: dict[str, AxisScore], axis: str) -> str:
    s = score.get(axis)
    if s is None or s.rmse_mm is None:
        return f"{axis}: no score"
    return f"{axis}: RMSE {s.rmse_mm * 1e3:.1f} µm"
