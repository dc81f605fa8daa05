"""Run folders of ``twin track`` and ``twin score``: track a rendered run, write the tidy
table, score the run against its ground truth."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from twin.errors import TwinError
from twin.fileio import atomic_text, atomic_write
from twin.jobs.folder import add_to_folder
from twin.scene.io import load_scene
from twin.scene.models import Scene
from twin.structure.truth import load_ground_truth
from twin.tracking.centroid import flag_names
from twin.tracking.convert import displacements_m
from twin.tracking.rois import Roi, rois_from_scene
from twin.tracking.sources import iter_frames
from twin.tracking.track import track_scene_frames
from twin.tracking.tracks import AXES, Tracks
from twin.validate.plots import plot_tracked_vs_true
from twin.validate.score import score_tracks


def is_run(path: Path) -> bool:
    return (path / "scene.toml").is_file() and (path / "frames").is_dir()


def run_rois(run_dir: Path) -> list[Roi]:
    """ROIs of a rendered run: each marker's predicted image plus a 12 px margin."""
    return rois_from_scene(load_scene(run_dir / "scene.toml"))


def write_tracks(
    path: Path,
    tracks: Tracks,
    frame_rate_hz: float | None,
    d_px: np.ndarray | None,
    d_m: np.ndarray | None,
) -> None:
    """Write the tidy tracks table: time_s, frame, marker, axis, position_px, px, mm, flags.

    Parameters
    ----------
    path : Path
        ``.parquet`` is written as Parquet, anything else as CSV (atomically either way).
    tracks : Tracks
        Centroids and flags.
    frame_rate_hz : float or None
        For the time column (empty without it).
    d_px, d_m : (T, M, 2) ndarray or None
        Displacements in pixels and metres (columns left empty without them).
    """
    table = _Tidy(tracks, frame_rate_hz, d_px, d_m)
    if path.suffix.lower() == ".parquet":
        _write_parquet(path, table)
    else:
        atomic_write(path, lambda tmp: _write_csv(tmp, table))
    add_to_folder(path.parent, [path])  # a run folder's record: its rerun removes it


def write_tracks_uff(
    path: Path,
    tracks: Tracks,
    frame_rate_hz: float | None,
    d_px: np.ndarray | None,
    d_m: np.ndarray | None,
) -> list[str]:
    """Write the displacements as UFF 58 time responses (:mod:`twin.analysis.uff`): in
    metres where ``d_m`` is given, else in pixels; the notes on channels not written whole.

    A one-line error where the frame rate is unknown or the frames are not evenly spaced
    (a 58 is evenly sampled)."""
    from twin.analysis.uff import track_datasets, write_uff

    if frame_rate_hz is None:
        raise TwinError(f"--uff {path}: the frame rate is unknown (give --fps)")
    steps = np.unique(np.diff(tracks.frame_index))
    if len(steps) > 1:
        raise TwinError(f"--uff {path}: the tracked frames are not evenly spaced")
    step = int(steps[0]) if len(steps) else 1
    d, unit = (d_m, "m") if d_m is not None else (d_px, "px")
    if d is None:
        raise TwinError(f"--uff {path}: no displacements to write")
    data = np.asarray(d, float).reshape(len(d), -1)
    chans = [(int(mid), axis) for mid in tracks.marker_ids for axis in AXES]
    datasets, notes = track_datasets(
        data, chans, frame_rate_hz / step, unit, start_s=tracks.frame_index[0] / frame_rate_hz
    )
    write_uff(path, datasets)
    add_to_folder(path.parent, [path])
    return notes


class _Tidy(NamedTuple):
    """What one tracks table is made of."""

    tracks: Tracks
    frame_rate_hz: float | None
    d_px: np.ndarray | None
    d_m: np.ndarray | None


def _write_csv(tmp: str, table: _Tidy) -> None:
    """The tidy table as CSV (the csv module's dialect: ``\r\n`` rows, nothing here
    needs quoting), formatted row by row from Python lists rather than cell by cell."""
    tracks, frame_rate_hz, d_px, d_m = table
    t, m = tracks.x_px.shape
    pos = np.stack([tracks.x_px, tracks.y_px], axis=-1).reshape(t, m * 2).tolist()
    px = None if d_px is None else d_px.reshape(t, m * 2).tolist()
    mm = None if d_m is None else (d_m * 1e3).reshape(t, m * 2).tolist()
    names: dict[int, str] = {}
    flags = [[names.setdefault(f, flag_names(f)) for f in row] for row in tracks.flags.tolist()]
    keys = [f"{int(mid)},{axis}" for mid in tracks.marker_ids for axis in AXES]
    with open(tmp, "w", newline="") as fh:
        fh.write("time_s,frame,marker,axis,position_px,px,mm,flags\r\n")
        for i, k in enumerate(tracks.frame_index.tolist()):
            head = f"{k / frame_rate_hz:.6f},{k}," if frame_rate_hz else f",{k},"
            p_row = px[i] if px is not None else None
            m_row = mm[i] if mm is not None else None
            fh.write(
                "".join(
                    f"{head}{key},{pos[i][c]:.4f},"
                    f"{'' if p_row is None else f'{p_row[c]:.4f}'},"
                    f"{'' if m_row is None else f'{m_row[c]:.5f}'},{flags[i][c // 2]}\r\n"
                    for c, key in enumerate(keys)
                )
            )


def _write_parquet(path: Path, tidy: _Tidy) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tracks, frame_rate_hz, d_px, d_m = tidy
    t, m = tracks.x_px.shape
    frame = np.repeat(tracks.frame_index, m * 2)
    marker = np.tile(np.repeat(tracks.marker_ids, 2), t)
    axis = np.tile(np.array(AXES * m), t)
    pos = np.stack([tracks.x_px, tracks.y_px], axis=-1).ravel()
    table = pa.table(
        {
            "time_s": frame / frame_rate_hz if frame_rate_hz else np.full(frame.shape, np.nan),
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


def track_run(
    run_dir: str | os.PathLike[str],
    *,
    threshold_dn: float = 10.0,
    method: str = "binary",
    fiducial: int | None = None,
    scaling: str = "projection",
    progress: Callable[[int], None] | None = None,
    camera: str | os.PathLike[str] | None = None,
) -> tuple[Tracks, np.ndarray, np.ndarray, Scene]:
    """Track a rendered run folder.

    Parameters
    ----------
    run_dir : path-like
        A folder with scene.toml and frames/ (``twin render``, ``twin run``, a dataset).
    threshold_dn : float
        Binarisation level θ.
    method : {"binary", "weighted"}
        Centroid method (printed targets are always tracked by DIC).
    fiducial : int, optional
        Marker whose image motion is subtracted [Eq. (4.1)].
    scaling : {"projection", "lut"}
        Pixels → metres by the exact projection or the look-up table s(D) [Eq. (3.12)].
    progress : callable, optional
        Called with the frames done per chunk.
    camera : path-like, optional
        A camera file (``twin camera calibrate``): positions undistorted by it, then
        converted through the scene's camera without its distortion.

    Returns
    -------
    tracks, d_px, d_m, scene
    """
    run = Path(run_dir)
    if not is_run(run):
        raise TwinError(f"{run}: not a rendered run (needs scene.toml and frames/)")
    scene = load_scene(run / "scene.toml")
    tracks = track_scene_frames(
        scene,
        iter_frames(run),
        run_rois(run),
        threshold_dn=threshold_dn,
        method=method,
        progress=progress,
    )
    convert = scene
    if camera is not None:
        from twin.tracking.camera_calibration import load_camera, undistort_tracks

        u0, v0 = scene.sensor.roi_box[:2]
        shape = scene.sensor.resolution_px[::-1]
        tracks = undistort_tracks(tracks, load_camera(camera), shape, (u0, v0))
        convert = scene.model_copy(
            update={"lens": scene.lens.model_copy(update={"distortion": None})}
        )
    d_px, d_m = displacements_m(tracks, convert, fiducial=fiducial, scaling=scaling)
    return tracks, d_px, d_m, scene


def score_run(
    run_dir: str | os.PathLike[str], *, threshold_dn: float = 10.0, scaling: str = "projection"
) -> dict:
    """Track a run and score it against its ground truth; writes score.json and score.png.

    Parameters
    ----------
    run_dir : path-like
        A rendered run folder with ground_truth.npz.
    threshold_dn : float
        Binarisation level θ.
    scaling : {"projection", "lut"}
        Pixels → metres.

    Returns
    -------
    dict
        What score.json holds: the settings and one row per marker axis.
    """
    run = Path(run_dir)
    tracks, _, d_m, scene = track_run(run, threshold_dn=threshold_dn, scaling=scaling)
    gt = load_ground_truth(run)
    rows = score_tracks(tracks, d_m, gt, scene)
    result = {
        "run": str(run),
        "threshold_dn": threshold_dn,
        "scaling": scaling,
        "frames": len(tracks.frame_index),
        "markers": [r.to_dict() for r in rows],
    }
    atomic_text(run / "score.json", json.dumps(result, indent=2))
    plot_tracked_vs_true(run / "score.png", tracks, d_m, gt, scene, rows)
    add_to_folder(run, [run / "score.json", run / "score.png"])
    return result
