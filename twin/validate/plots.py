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
) -> None:
    """The most moving marker's tracked displacement against the truth, both axes."""
    from matplotlib.figure import Figure

    truth = truth_at_frames(gt, scene, tracks.frame_index)
    t = tracks.frame_index / scene.camera.frame_rate_hz
    moving = [r for r in rows if r.axis == "vertical" and r.true_peak_mm]
    pick = max(moving, key=lambda r: r.true_peak_mm).marker if moving else tracks.marker_ids[0]
    j = int(np.flatnonzero(tracks.marker_ids == pick)[0])
    g = list(gt.marker_ids).index(pick)
    fig = Figure(figsize=(9, 5))
    axes = fig.subplots(2, 1, sharex=True)
    for a, ax in enumerate(axes):
        ax.plot(t, truth[:, g, a] * 1e3, "k-", lw=1, label="true (mid-exposure)")
        ax.plot(t, d_m[:, j, a] * 1e3, "C0.", ms=2, label="tracked")
        ax.set_ylabel(f"{AXES[a]} (mm)")
    axes[0].set_title(f"marker {pick}: tracked against true displacement")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("time (s)")
    save_figure(fig, path)
