"""The main job: structure → render → track → score → analyse, with a summary and a report.

``run_scene`` keeps frames in memory between rendering and tracking (writing only a sample
of them as PNG), so a 10 s, 240 fps, 18-marker run takes about a minute here.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from twin.analysis.identify import compare_with_fe, identify_modes
from twin.backend import load_mitsuba
from twin.fileio import write_png
from twin.jobs.track import write_tracks
from twin.optics.layout import SceneLayout, scene_layout
from twin.plan.checks import measurability_problems, require_measurable
from twin.render.staged import frame_renderer
from twin.scene.io import save_scene
from twin.scene.models import Scene
from twin.structure.simulate import simulate
from twin.structure.truth import save_ground_truth
from twin.tracking.convert import displacements_m
from twin.tracking.rois import overlapping, rois_from_scene
from twin.tracking.track import track_scene_frames
from twin.validate.plots import plot_tracked_vs_true
from twin.validate.score import score_tracks

Progress = Callable[[str, int, int], None]


def run_scene(
    scene: Scene,
    out_dir: str | os.PathLike[str],
    *,
    spp: int = 64,
    seed: int = 0,
    sample_every: int = 100,
    progress: Progress | None = None,
    force: bool = False,
) -> dict:
    """Run the whole twin on ``scene`` and write everything into ``out_dir``.

    Writes ground_truth.npz, markers.csv, modes.json, scene.toml, frames/ (every
    ``sample_every``-th frame), tracks.csv, score.png, analysis plots, summary.json and
    report.html. Returns the summary. An unmeasurable scene is refused first unless
    ``force`` (then the problems are listed in the summary).
    """
    if not force:
        require_measurable(scene)  # before anything is rendered or written
    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)

    def step(stage: str, done: int, total: int) -> None:
        if progress:
            progress(stage, done, total)

    layout = scene_layout(scene)
    step("structure", 0, 1)
    gt, model, basis = simulate(scene)
    save_ground_truth(gt, out)
    save_scene(scene, out / "scene.toml")
    step("structure", 1, 1)
    mi = load_mitsuba("llvm_ad_mono")
    renderer = frame_renderer(
        mi, scene, gt, spp=spp, seed=seed, progress=lambda d, t: step("render markers", d, t)
    )
    n = len(gt.times_s)

    def frames() -> Iterator[tuple[int, np.ndarray]]:
        for k in range(n):
            frame = renderer.expose(renderer.radiance_fast(gt, k), k)
            if k % sample_every == 0:
                write_png(out / "frames" / f"frame_{k:06d}.png", frame)
            step("frames → tracking", k + 1, n)
            yield k, frame

    rois = rois_from_scene(scene)
    tracks = track_scene_frames(scene, frames(), rois)
    # ch. 4 (printed targets, one fiducial on the abutment): camera motion compensated by
    # the fiducial's image motion, Eq. (4.1)
    fiducials = [m.id for m in scene.markers if m.fiducial]
    printed = bool(scene.markers) and all(m.kind == "printed" for m in scene.markers)
    fiducial = fiducials[0] if printed and len(fiducials) == 1 else None
    d_px, d_m = displacements_m(tracks, scene, fiducial=fiducial)
    write_tracks(out / "tracks.csv", tracks, scene.camera.frame_rate_hz, d_px, d_m)
    scores = score_tracks(tracks, d_m, gt, scene)
    plot_tracked_vs_true(out / "score.png", tracks, d_m, gt, scene, scores)
    step("analysis", 0, 1)
    fs = scene.camera.frame_rate_hz
    moving = [i for i, m in enumerate(scene.markers) if not m.fiducial]
    chans = [(scene.markers[i].id, ax) for i in moving for ax in ("lateral", "vertical")]
    data = np.stack([d_m[:, i, a] for i in moving for a in range(2)], axis=1) * 1e3
    start = (scene.load.tap_time_s + 0.05) if scene.load and scene.load.kind == "tap" else 0.0
    diagram: list = []
    try:
        modes = identify_modes(data, chans, fs, start_s=start, diagram=diagram)
        compare_with_fe(modes, scene)
    except Exception as exc:  # an analysis that finds nothing must not lose the run
        modes = []
        (out / "analysis_error.txt").write_text(str(exc))
    from twin.analysis.plots import save_field_plots, save_plots

    plots = save_plots(out, data[round(start * fs) :], chans, fs, modes, diagram)
    field_plots, events = save_field_plots(out, data, chans, fs, scene)
    step("analysis", 1, 1)
    views3d, views_note = [], None
    try:  # off-screen OpenGL may be missing on a server: the run goes on without the views
        from twin.report.view3d import report_views

        views3d = report_views(scene, model, basis, out)
    except Exception as exc:
        views_note = f"3-D views unavailable: {type(exc).__name__}: {exc}"
    traffic = None
    if scene.load is not None and scene.load.kind == "traffic" and scene.structure is not None:
        from twin.traffic.field import traffic_stage

        ids = [scene.markers[i].id for i in moving]
        vertical = np.stack([d_m[:, i, 1] for i in moving], axis=1) * 1e3
        traffic = traffic_stage(scene, out, gt.times_s, ids, vertical, progress=step)
        field_plots += [out / name for name in traffic["plots"]]
    summary = {
        "scene": scene.name,
        "frames": n,
        "frame_rate_hz": fs,
        "markers": [
            {
                k: r[k]
                for k in (
                    "marker",
                    "axis",
                    "rmse_mm",
                    "max_error_mm",
                    "bias_mm",
                    "noise_mm",
                    "rmse_px",
                    "flagged",
                )
            }
            for r in scores
        ],
        "modes": [
            {
                "frequency_hz": m["frequency_hz"],
                "damping_ratio": m["damping_ratio"],
                "direction": m["direction"],
                "fe_frequency_hz": m.get("fe_frequency_hz"),
                "fe_kind": m.get("fe_kind"),
                "mac": m.get("mac"),
            }
            for m in modes
        ],
        "fe_modes": [
            {"frequency_hz": float(f), "kind": k}
            for f, k in zip(basis.frequencies_hz[:10], basis.kinds[:10], strict=False)
        ],
        "optics": {
            "depth_of_field_m": [layout.near_m, layout.far_m],
            "all_in_depth_of_field": all(m.in_depth_of_field for m in layout.markers),
            "overlapping_rois": overlapping(rois),
            "markers": [
                {
                    "id": m.id,
                    "optical_path_m": m.optical_path_m,
                    "predicted_diameter_px": m.apparent_diameter_px,
                    "measured_diameter_px": float(np.nanmedian(tracks.diameter_px[:, j])),
                    "sf_vertical_mm_per_px": m.sf_vertical_mm_per_px,
                }
                for j, m in enumerate(layout.markers)
            ],
        },
        "deflection_events": events,
        "eq_4_1_fiducial": fiducial,
        "problems": measurability_problems(scene),
    }
    if traffic is not None:
        summary["traffic"] = traffic
    if views_note:
        summary["problems"].append(views_note)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    error_plot = plot_error_vs_distance(out / "error_vs_distance.png", summary, layout)
    from twin.report.html import write_report

    write_report(
        out,
        summary,
        [*views3d, out / "score.png", error_plot, *plots, *field_plots],
        sample_frame=out / "frames" / "frame_000000.png",
        rois=rois,
    )
    return summary


def plot_error_vs_distance(path: Path, summary: dict, layout: SceneLayout) -> Path:
    """RMSE of every marker axis against its optical path, coloured by blur (px)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_id = {m.id: m for m in layout.markers}
    fig, ax = plt.subplots(figsize=(7, 4))
    for axis, mark in (("lateral", "s"), ("vertical", "o")):
        rows = [r for r in summary["markers"] if r["axis"] == axis and r["rmse_mm"] is not None]
        sc = ax.scatter(
            [by_id[r["marker"]].optical_path_m for r in rows],
            [r["rmse_mm"] * 1e3 for r in rows],
            c=[by_id[r["marker"]].blur_px for r in rows],
            marker=mark,
            cmap="viridis",
            label=axis,
        )
    fig.colorbar(sc, ax=ax, label="blur (px, Eq. 3.4)")
    ax.set_xlabel("optical path length (m)")
    ax.set_ylabel("tracking RMSE (µm)")
    ax.legend(fontsize=8)
    ax.set_title("error against distance and blur")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
