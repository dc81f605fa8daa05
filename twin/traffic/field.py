"""The traffic stage of the field job: the side-view camera counts the scene's vehicles,
the counts are scored against the truth and joined to the measured displacements."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from twin.analysis.field import differential_displacement, span_markers
from twin.fileio import atomic_text, write_csv_rows
from twin.scene.models import Scene
from twin.traffic.counting import CountingConfig, count_vehicles
from twin.traffic.events import LARGE_VEHICLE_M, MIN_COVERAGE, plot_traffic, vehicle_effects
from twin.traffic.score import score_counts, true_passes
from twin.traffic.sideview import SideView, SideViewRenderer
from twin.traffic.table import count_rows, write_counts

RUN_VIDEO = "side_view.avi"
RUN_CONFIG = "counting.json"


def side_view_for(scene: Scene) -> tuple[SideView, tuple[float, float]]:
    """The counting camera centred on the scene's span, and the span's z range."""
    st = scene.structure
    z0, z1 = st.origin_m[2], st.origin_m[2] + st.length_m
    return SideView(center_z_m=(z0 + z1) / 2, seed=scene.load.seed), (z0, z1)


def _vehicle_effects(
    scene: Scene,
    out: Path,
    counted: list,
    times_s: np.ndarray,
    marker_ids: list[int],
    vertical_mm: np.ndarray,
) -> tuple[list[dict], list[Path]]:
    """Each counted vehicle's displacement effect [Eq. (4.2) between mid-span and a
    support]: vehicle_effects.csv, large_vehicles.csv and the Fig. 4.12/4.13 plots."""
    pair = span_markers(scene, marker_ids)
    if pair is None:  # no number without the data: None with the reason, never 0.0
        diff = None
    else:
        col = {m: j for j, m in enumerate(marker_ids)}
        diff = differential_displacement(vertical_mm[:, col[pair[0]]], vertical_mm[:, col[pair[1]]])
    effects = vehicle_effects(counted, times_s, vertical_mm, marker_ids, diff)
    cols = list(effects[0]) if effects else ["time_s", "id", "direction", "length_m", "speed_km_h"]
    write_csv_rows(out / "vehicle_effects.csv", effects, cols)
    large = [e for e in effects if e["large"]]
    write_csv_rows(out / "large_vehicles.csv", large, cols)
    plots = plot_traffic(out, effects, scene.structure.length_m) if effects else []
    return large, plots


def _largest(vertical_mm: np.ndarray, marker_ids: list[int]) -> tuple[float | None, str | None]:
    """The record's largest |displacement|, or None with the reason where a marker's valid
    samples are fewer than :data:`~twin.traffic.events.MIN_COVERAGE` of the record (the
    lost ones may hold it)."""
    if not vertical_mm.size:
        return None, "no marker displacement recorded"
    valid = np.isfinite(vertical_mm).sum(axis=0)
    n = len(vertical_mm)
    short = [j for j in range(vertical_mm.shape[1]) if valid[j] < MIN_COVERAGE * n]
    if short:
        j = min(short, key=lambda j: valid[j])
        return None, f"marker {marker_ids[j]} lost in {n - int(valid[j])} of {n} frames"
    return float(np.nanmax(np.abs(vertical_mm))), None


def _count_side_view(
    renderer: SideViewRenderer,
    view,
    cfg: CountingConfig,
    n: int,
    video_dir: Path | None,
    progress: Callable[[str, int, int], None] | None,
) -> list:
    """Render ``n`` side-view frames and count the vehicles in them as they come; with
    ``video_dir``, the frames also go to ``side_view.avi`` there (MJPG, renamed into place
    when complete)."""
    writer = None
    if video_dir is not None:
        tmp = video_dir / f".{RUN_VIDEO}.tmp.avi"
        size = (view.width_px, view.height_px)
        writer = cv2.VideoWriter(
            str(tmp), cv2.VideoWriter_fourcc(*"MJPG"), view.frame_rate_hz, size, False
        )

    def frames():
        for k in range(n):
            f = renderer.frame(k, view.roi_rows)
            if writer is not None:
                writer.write(f)
            if progress:
                progress("side view → counting", k + 1, n)
            yield k, f

    try:
        counted = count_vehicles(frames(), cfg)
    finally:
        if writer is not None:
            writer.release()
    if writer is not None:
        tmp.replace(video_dir / RUN_VIDEO)
    return counted


def traffic_stage(
    scene: Scene,
    out: Path,
    times_s: np.ndarray,
    marker_ids: list[int],
    vertical_mm: np.ndarray,
    *,
    write_video: bool = True,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict:
    """Render and count the side view of the scene's traffic; join the counts to the
    displacement record.

    Parameters
    ----------
    scene : Scene
        A field scene with a traffic load.
    out : Path
        The run folder.
    times_s : (T,) ndarray
        Frame times of the displacement record.
    marker_ids : list of int
        The moving markers, in the columns' order.
    vertical_mm : (T, M) ndarray
        Their vertical displacement (fiducial already removed).
    write_video : bool
        Write ``side_view.avi`` (the deck band; MJPG).
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    dict
        The summary's ``traffic`` section. Also writes ``counting.json``, ``traffic.csv``,
        ``vehicle_effects.csv``, ``large_vehicles.csv`` and the Fig. 4.12/4.13 plots.
    """
    view, span = side_view_for(scene)
    vehicles = list(scene.load.vehicles)
    cfg = CountingConfig.from_view(view)
    atomic_text(out / RUN_CONFIG, json.dumps(cfg.to_dict(), indent=2))
    n = int(np.rint(times_s[-1] * view.frame_rate_hz)) + 1
    renderer = SideViewRenderer(view, vehicles, span=span)
    counted = _count_side_view(renderer, view, cfg, n, out if write_video else None, progress)
    write_counts(out / "traffic.csv", counted)
    truth = true_passes(view, vehicles, span, n / view.frame_rate_hz)
    score = score_counts(counted, truth)
    large, plots = _vehicle_effects(scene, out, counted, times_s, marker_ids, vertical_mm)
    peak, why = _largest(vertical_mm, marker_ids)
    return {
        "counted": count_rows(counted),
        "score": score,
        "large_vehicles": large,
        "large_vehicle_threshold_m": LARGE_VEHICLE_M,
        "largest_displacement_mm": peak,
        "largest_displacement_reason": why,
        "span_over_1000_mm": scene.structure.length_m,
        "plots": [p.name for p in plots],
    }
