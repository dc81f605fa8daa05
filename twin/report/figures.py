"""Summary figures of a run that no single stage owns."""

from __future__ import annotations

from pathlib import Path

from twin.fileio import save_figure
from twin.optics.layout import SceneLayout
from twin.validate.score import AxisScore


def plot_error_vs_distance(path: Path, scores: list[AxisScore], layout: SceneLayout) -> Path:
    """RMSE of every marker axis against its optical path, coloured by blur (px)."""
    from matplotlib.figure import Figure

    by_id = {m.id: m for m in layout.markers}
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    sc = None
    for axis, mark in (("lateral", "s"), ("vertical", "o")):
        rows = [r for r in scores if r.axis == axis and r.rmse_mm is not None]
        if not rows:
            continue
        sc = ax.scatter(
            [by_id[r.marker].optical_path_m for r in rows],
            [r.rmse_mm * 1e3 for r in rows],
            c=[by_id[r.marker].blur_px for r in rows],
            marker=mark,
            cmap="viridis",
            label=axis,
        )
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="blur (px, Eq. (3.4))")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no marker axis has a valid sample", ha="center", transform=ax.transAxes)
    ax.set_xlabel("optical path length (m)")
    ax.set_ylabel("tracking RMSE (µm)")
    ax.set_title("error against distance and blur")
    save_figure(fig, path)
    return path
