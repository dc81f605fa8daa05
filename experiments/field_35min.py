"""The 35-minute field experiment of thesis §4.4 reproduced with known truth at every step.

A seeded traffic stream (4.13 vehicles/min eastbound, 3.25 westbound, kei cars, cars,
light trucks and Table 4.2 trucks around 45 km/h, pedestrians) drives the field girder
for 35 minutes. The side-view camera (1920 × 1080, 60 fps) is rendered over the deck band
and counted by the §4.3.3 pipeline; counts, lengths and speeds are scored against the
generator. Vehicles are joined by time to the guardrail displacements; the large ones
(≥ 7.9 m) give a Table 4.3-style table. For the ``--dic-events`` largest events the
front camera's frames (1920 × 1080, F/16, 60 fps) are rendered and tracked by DIC in a
5 s window and the measured peaks are scored against the truth.

Usage: ``python experiments/field_35min.py [--out DIR] [--minutes M] [--dic-events N]``
→ ``counts.csv``, ``counting_score.csv``, ``vehicle_effects.csv``, ``large_vehicles.csv``,
``field_35min.csv`` (summary beside the thesis) and PNGs (counts over time, the
differential displacement with the events, Fig. 4.12 / 4.13 analogues).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import console, print_table, save_figure, write_csv
from rich.progress import Progress

from twin.allocator import keep_freed_memory
from twin.analysis.field import differential_displacement, span_markers
from twin.scene import load_scene
from twin.structure.simulate import simulate
from twin.traffic.counting import CountingConfig, count_vehicles
from twin.traffic.events import LARGE_VEHICLE_M, clock, plot_traffic, vehicle_effects
from twin.traffic.generator import TrafficSpec, with_traffic
from twin.traffic.score import score_counts, true_passes
from twin.traffic.sideview import SideView, SideViewRenderer
from twin.traffic.table import count_rows

THESIS = {
    "eastbound_per_min": 4.13,
    "westbound_per_min": 3.25,
    "eastbound_counted": 188,
    "westbound_counted": 148,
    "largest_displacement_mm": 6.944,
    "large_passes_over_2_5_mm": 4,
}


def dic_check(scene, gt, events, n_events, spp=64):
    """Render and DIC-track the front camera around the largest events; measured against
    true peak displacement change in each window."""
    from twin.backend import load_mitsuba
    from twin.render.staged import frame_renderer
    from twin.tracking.convert import displacements_m
    from twin.tracking.rois import rois_from_scene
    from twin.tracking.track import track_scene_frames

    fps = scene.camera.frame_rate_hz
    pick = sorted(events, key=lambda e: -abs(e["differential_mm"]))[:n_events]
    if not pick:
        return []
    mi = load_mitsuba("llvm_ad_mono")
    renderer = frame_renderer(mi, scene, gt, spp=spp)
    rois = rois_from_scene(scene)
    ids = [m.id for m in scene.markers]
    rows = []
    for e in pick:
        k0 = max(0, int((e["time_s"] - 2.0) * fps))
        k1 = min(len(gt.times_s), int((e["time_s"] + 3.0) * fps))
        frames = ((k, f) for k, f in renderer.frames(gt, range(k0, k1)))
        tracks = track_scene_frames(scene, frames, rois)
        _, d_m = displacements_m(tracks, scene)
        j = ids.index(e["peak_marker"])
        meas = d_m[:, j, 1] * 1e3
        t_mid = gt.times_s[k0:k1] + scene.camera.exposure_s / 2
        true = np.interp(t_mid, gt.times_s, gt.marker_displacement_m[:, j, 1]) * 1e3
        true -= true[0]
        rows.append(
            {
                "time": clock(e["time_s"]),
                "id": e["id"],
                "marker": e["peak_marker"],
                "true_peak_change_mm": round(float(true[np.abs(true).argmax()]), 3),
                "dic_peak_change_mm": round(float(meas[np.abs(meas).argmax()]), 3),
                "dic_rmse_mm": round(float(np.sqrt(np.nanmean((meas - true) ** 2))), 4),
            }
        )
    return rows


def main() -> None:
    keep_freed_memory()  # as twin does (twin.allocator)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out") / "field_35min")
    parser.add_argument("--minutes", type=float, default=35.0)
    parser.add_argument("--dic-events", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    base = load_scene("field_girder")
    st = base.structure
    span = (st.origin_m[2], st.origin_m[2] + st.length_m)
    spec = TrafficSpec(duration_s=args.minutes * 60, seed=args.seed)
    scene, vehicles, walkers = with_traffic(base, spec)
    t0 = time.perf_counter()
    gt, _, _ = simulate(scene)
    console.print(
        f"{len(vehicles)} vehicles, {len(walkers)} pedestrians; structure solved in "
        f"{time.perf_counter() - t0:.1f} s"
    )
    view = SideView(center_z_m=sum(span) / 2, seed=args.seed)
    side = SideViewRenderer(view, vehicles, walkers, span=span)
    n = len(gt.times_s)
    with Progress(console=console) as bar:
        task = bar.add_task("side view → counting", total=n)
        frames = ((k, side.frame(k, view.roi_rows)) for k in range(n))
        counted = count_vehicles(
            frames, CountingConfig.from_view(view), progress=lambda d: bar.update(task, completed=d)
        )
    truth = true_passes(view, vehicles, span, n / view.frame_rate_hz)
    score = score_counts(counted, truth)
    write_csv(out / "counts.csv", count_rows(counted))
    write_csv(out / "counting_score.csv", [{"direction": d, **s} for d, s in score.items()])
    moving = [j for j, m in enumerate(scene.markers) if not m.fiducial]
    ids = [scene.markers[j].id for j in moving]
    vertical = gt.marker_displacement_m[:, moving, 1] * 1e3
    mid, sup = span_markers(scene, ids)
    diff = differential_displacement(vertical[:, ids.index(mid)], vertical[:, ids.index(sup)])
    effects = vehicle_effects(counted, gt.times_s, vertical, ids, diff)
    large = [e for e in effects if e["large"]]
    write_csv(out / "vehicle_effects.csv", effects)
    table = [
        {
            "time": clock(e["time_s"]),
            "id": e["id"],
            "direction": e["direction"],
            "length_m": e["length_m"],
            "speed_km_h": e["speed_km_h"],
            "peak_mm": e["peak_mm"],
            "marker": e["peak_marker"],
            f"D_M{mid}-M{sup}_mm": e["differential_mm"],
        }
        for e in large
    ]
    write_csv(out / "large_vehicles.csv", table)
    dic = dic_check(scene, gt, large, args.dic_events)
    if dic:
        write_csv(out / "dic_events.csv", dic)
    k_peak = np.unravel_index(np.abs(vertical).argmax(), vertical.shape)
    minutes = args.minutes
    summary = [
        {
            "quantity": "eastbound vehicles (true / counted)",
            "twin": f"{score['eastbound']['true']} / {score['eastbound']['counted']}",
            "thesis": f"{THESIS['eastbound_per_min']}/min x {minutes:g} min = "
            f"{THESIS['eastbound_per_min'] * minutes:.0f} (printed 188: 45.5 min, E13)",
        },
        {
            "quantity": "westbound vehicles (true / counted)",
            "twin": f"{score['westbound']['true']} / {score['westbound']['counted']}",
            "thesis": f"{THESIS['westbound_per_min']}/min x {minutes:g} min = "
            f"{THESIS['westbound_per_min'] * minutes:.0f} (printed 148: 45.5 min, E13)",
        },
        *(
            {
                "quantity": f"{d}: precision / recall",
                "twin": f"{s['precision']:.3f} / {s['recall']:.3f}",
                "thesis": "—",
            }
            for d, s in score.items()
        ),
        *(
            {
                "quantity": f"{d}: length / speed error, mean (max)",
                "twin": f"{s['length_error_mean_m']:.3f} ({s['length_error_max_m']:.3f}) m, "
                f"{s['speed_error_mean_km_h']:.2f} ({s['speed_error_max_km_h']:.2f}) km/h",
                "thesis": "—",
            }
            for d, s in score.items()
        ),
        {
            "quantity": "largest displacement (true), marker",
            "twin": f"{abs(vertical[k_peak]):.3f} mm, M{ids[k_peak[1]]}",
            "thesis": "6.944 mm, M4",
        },
        {
            "quantity": "span/1000 limit (Table 4.1)",
            "twin": f"{st.length_m:.0f} mm: "
            + ("passes" if abs(vertical[k_peak]) < st.length_m else "fails"),
            "thesis": "25 mm: passes",
        },
        {
            "quantity": f"large vehicles (>= {LARGE_VEHICLE_M} m) counted",
            "twin": str(len(large)),
            "thesis": "—",
        },
        {
            "quantity": "large passes with |D| > 2.5 mm",
            "twin": str(sum(abs(e["differential_mm"]) > 2.5 for e in large)),
            "thesis": "4 (Table 4.3)",
        },
    ]
    write_csv(out / "field_35min.csv", summary)
    # plots: cumulative counts (Fig. 4.11), differential displacement with events
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for d in ("eastbound", "westbound"):
        tt = sorted(c.time_s for c in counted if c.direction == d)
        axes[0].step(np.array(tt) / 60, np.arange(1, len(tt) + 1), where="post", label=d)
    axes[0].set_ylabel("vehicles counted")
    axes[0].legend(fontsize=8)
    axes[1].plot(gt.times_s / 60, diff, lw=0.5, label=f"D = M{mid} − M{sup} (Eq. 4.2, true)")
    for e in large:
        axes[1].axvline(e["time_s"] / 60, color="C3", lw=0.6, alpha=0.6)
    axes[1].axhline(-2.5, color="k", ls=":", lw=0.8, label="−2.5 mm")
    axes[1].set_xlabel("time (min)")
    axes[1].set_ylabel("mm")
    axes[1].legend(fontsize=8)
    save_figure(fig, out / "field_35min.png")
    plot_traffic(out, effects, st.length_m)
    print_table("Field experiment (thesis §4.4) — twin against thesis", summary)
    print_table("Large vehicles (cf. Table 4.3)", table)
    if dic:
        print_table("DIC on rendered frames around the largest events", dic)
    console.print(f"wrote {out}")


if __name__ == "__main__":
    main()
