"""Track a rendered run (or any frames) and write the tidy table; score a run."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.fileio import atomic_write
from twin.scene.io import load_scene
from twin.scene.models import Scene
from twin.structure.simulate import GroundTruth
from twin.tracking.centroid import flag_names
from twin.tracking.convert import displacements_m
from twin.tracking.rois import Roi, rois_from_scene
from twin.tracking.sources import iter_frames
from twin.tracking.track import Tracks, track
from twin.validate.score import AXES, score_tracks


def is_run(path: Path) -> bool:
    return (path / "scene.toml").is_file() and (path / "frames").is_dir()


def run_rois(run_dir: Path) -> list[Roi]:
    """ROIs of a rendered run: each marker's predicted image plus a 12 px margin."""
    return rois_from_scene(load_scene(run_dir / "scene.toml"))


def track_dic(
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    margin_px: int = 12,
    facet_scale: float = 0.8,
) -> Tracks:
    """DIC: a facet of ``facet_scale`` × (ROI − 2·margin) centred in each ROI, searched
    ±margin/2 px, forward against the first frame; positions are the facet centres in frame
    pixels (NaN when the correlation is lost)."""
    from twin.tracking.centroid import LOST
    from twin.tracking.dic import Facet, dic_displacements

    frames = iter(frames)
    k0, ref = next(frames)
    facets = []
    for r in rois:
        size = max(8, round(facet_scale * (min(r.width, r.height) - 2 * margin_px)))
        facets.append(
            Facet(r.marker_id, r.x0 + (r.width - size) // 2, r.y0 + (r.height - size) // 2, size)
        )
    idx = [k0]

    def rest():
        yield ref
        for k, f in frames:
            idx.append(k)
            yield f

    d, _ = dic_displacements(ref, rest(), facets, search_px=margin_px // 2)
    cx = np.array([f.x0 + (f.size - 1) / 2 for f in facets])
    cy = np.array([f.y0 + (f.size - 1) / 2 for f in facets])
    lost = np.isnan(d[..., 0])
    return Tracks(
        np.array(idx),
        np.array([f.marker_id for f in facets]),
        cx + d[..., 0],
        cy + d[..., 1],
        np.full(lost.shape, np.nan),
        np.where(lost, LOST, 0),
    )


def write_tracks(
    path: Path, tracks: Tracks, fps: float | None, d_px: np.ndarray | None, d_m: np.ndarray | None
) -> None:
    """Tidy table: time_s, frame, marker, axis, position_px, px, mm, flags — Parquet when
    ``path`` ends in ``.parquet``, else CSV (atomic write either way)."""
    if path.suffix.lower() == ".parquet":
        _write_parquet(path, tracks, fps, d_px, d_m)
        return
    atomic_write(path, lambda tmp: _write_csv(tmp, tracks, fps, d_px, d_m))


def _write_csv(
    tmp: str, tracks: Tracks, fps: float | None, d_px: np.ndarray | None, d_m: np.ndarray | None
) -> None:
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "frame", "marker", "axis", "position_px", "px", "mm", "flags"])
        for t, k in enumerate(tracks.frame_index):
            for j, mid in enumerate(tracks.marker_ids):
                for a, axis in enumerate(AXES):
                    pos = (tracks.x_px if a == 0 else tracks.y_px)[t, j]
                    w.writerow(
                        [
                            f"{k / fps:.6f}" if fps else "",
                            int(k),
                            int(mid),
                            axis,
                            f"{pos:.4f}",
                            "" if d_px is None else f"{d_px[t, j, a]:.4f}",
                            "" if d_m is None else f"{d_m[t, j, a] * 1e3:.5f}",
                            flag_names(int(tracks.flags[t, j])),
                        ]
                    )


def _write_parquet(
    path: Path, tracks: Tracks, fps: float | None, d_px: np.ndarray | None, d_m: np.ndarray | None
) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    t, m = tracks.x_px.shape
    frame = np.repeat(tracks.frame_index, m * 2)
    marker = np.tile(np.repeat(tracks.marker_ids, 2), t)
    axis = np.tile(np.array(AXES * m), t)
    pos = np.stack([tracks.x_px, tracks.y_px], axis=-1).ravel()
    table = pa.table(
        {
            "time_s": frame / fps if fps else np.full(frame.shape, np.nan),
            "frame": frame,
            "marker": marker,
            "axis": axis,
            "position_px": pos,
            "px": d_px.ravel() if d_px is not None else np.full(pos.shape, np.nan),
            "mm": d_m.ravel() * 1e3 if d_m is not None else np.full(pos.shape, np.nan),
            "flags": np.repeat([flag_names(int(f)) for f in tracks.flags.ravel()], 2),
        }
    )
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def track_scene_frames(
    scene: Scene,
    frames: Iterable[tuple[int, np.ndarray]],
    rois: list[Roi],
    *,
    threshold: float = 10.0,
    method: str = "binary",
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Track a scene's frames the way its markers need: DIC for printed targets (ch. 4),
    binarised moments (or ``method``) for corner cubes and LEDs."""
    if all(m.kind == "printed" for m in scene.markers):
        return track_dic(frames, rois)
    return track(frames, rois, threshold=threshold, method=method, progress=progress)


def track_run(
    run_dir: str | os.PathLike[str],
    *,
    threshold: float = 10.0,
    method: str = "binary",
    fiducial: int | None = None,
    scaling: str = "projection",
    progress: Callable[[int], None] | None = None,
) -> tuple[Tracks, np.ndarray, np.ndarray, Scene]:
    """Track a rendered run folder; returns (tracks, d_px, d_m, scene)."""
    run = Path(run_dir)
    if not is_run(run):
        raise TwinError(f"{run}: not a rendered run (needs scene.toml and frames/)")
    scene = load_scene(run / "scene.toml")
    tracks = track_scene_frames(
        scene,
        iter_frames(run),
        run_rois(run),
        threshold=threshold,
        method=method,
        progress=progress,
    )
    d_px, d_m = displacements_m(tracks, scene, fiducial=fiducial, scaling=scaling)
    return tracks, d_px, d_m, scene


def load_truth(run: Path) -> GroundTruth:
    data = np.load(run / "ground_truth.npz")
    return GroundTruth(
        times_s=data["times_s"],
        marker_ids=data["marker_ids"],
        marker_rest_m=data["marker_rest_m"],
        marker_displacement_m=data["marker_displacement_m"],
        modal_coordinates=data["modal_coordinates"],
        frequencies_hz=data["frequencies_hz"],
        kinds=tuple(data["kinds"]),
        damping_ratios=data["damping_ratios"],
        node_displacement_m=None,
    )


def score_run(
    run_dir: str | os.PathLike[str], *, threshold: float = 10.0, scaling: str = "projection"
) -> dict:
    """Track a run and score it against its ground truth; writes score.json and score.png."""
    run = Path(run_dir)
    tracks, _, d_m, scene = track_run(run, threshold=threshold, scaling=scaling)
    gt = load_truth(run)
    rows = score_tracks(tracks, d_m, gt, scene)
    result = {
        "run": str(run),
        "threshold": threshold,
        "scaling": scaling,
        "frames": len(tracks.frame_index),
        "markers": rows,
    }
    (run / "score.json").write_text(json.dumps(result, indent=2))
    plot_tracked_vs_true(run / "score.png", tracks, d_m, gt, scene, rows)
    return result


def plot_tracked_vs_true(
    path: Path, tracks: Tracks, d_m: np.ndarray, gt: GroundTruth, scene: Scene, rows: list
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from twin.validate.score import truth_at_frames

    truth = truth_at_frames(gt, scene, tracks.frame_index)
    t = tracks.frame_index / scene.camera.frame_rate_hz
    moving = [r for r in rows if r["axis"] == "vertical" and r["true_peak_mm"]]
    pick = (
        max(moving, key=lambda r: r["true_peak_mm"])["marker"] if moving else tracks.marker_ids[0]
    )
    j = int(np.flatnonzero(tracks.marker_ids == pick)[0])
    g = list(gt.marker_ids).index(pick)
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for a, ax in enumerate(axes):
        ax.plot(t, truth[:, g, a] * 1e3, "k-", lw=1, label="true (mid-exposure)")
        ax.plot(t, d_m[:, j, a] * 1e3, "C0.", ms=2, label="tracked")
        ax.set_ylabel(f"{AXES[a]} (mm)")
    axes[0].set_title(f"marker {pick}: tracked against true displacement")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
