"""A stranger's bridge end to end: a 32 m two-girder span, 14 corner cubes, the far girder
seen through a half mirror and a plate mirror, a truck and a car — does ``twin run``
deliver what ``twin plan`` promised?

The scene (written here, not in ``scenes/``): a simply supported composite span of two
plate girders 2.5 m apart, 10 m beyond the camera, which stands on the abutment 1.5 m below
the deck; 7 hollow corner cubes (50 mm) every 4 m under each girder; the camera (100 mm,
2048 × 2048 at 100 fps) sees the near girder directly and the far one through the 50/50
half mirror of its coaxial light and a plate mirror 3.1 m aside; overcast daylight behind.
A three-axle truck and a car cross in opposite lanes.

Printed: the plan's verdict (exit code, problems) and, when it measures, per marker axis
the planned resolution against the measured RMSE and the valid fraction, and per large
vehicle its peak against the truth at its marker (or null with the reason).

Usage: ``python experiments/two_girder.py [--out DIR]`` → ``two_girder.csv`` (one row per
marker axis) and ``two_girder.png`` (planned against measured RMSE), plus the scene and
the run folder.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import console, output_dir, save_figure, write_csv

from twin.plan.planner import predictions
from twin.scene import save_scene
from twin.scene.models import Scene

SPACING_M = 2.5
CAMERA = [-1.25, -1.5, 0.0]
MIRROR_X_M = CAMERA[0] + SPACING_M + 1.0  # the far girder's images 1 m aside


def scene() -> Scene:
    """The two-girder bridge (see the module's description)."""
    markers = []
    for g, x in enumerate((-SPACING_M / 2, SPACING_M / 2)):
        for k in range(7):
            markers.append(
                {
                    "id": 7 * g + k + 1,
                    "kind": "hollow_corner_cube",
                    "diameter_m": 0.05,
                    "attach_m": [x, -0.6, 14.0 + 4.0 * k],
                    "jig_offset_m": [0.3 * (k % 2) * (1 if g else -1), 0.0, 0.0],
                    "side": "left" if g else "right",
                    "view": ["half_mirror", "plate_mirror"] if g else [],
                }
            )
    data = {
        "name": "Two-girder bridge, 32 m (experiments/two_girder.py)",
        "camera": {
            "position_m": CAMERA,
            "look_at_m": [CAMERA[0] - 0.3, -0.6, 26.0],
            "frame_rate_hz": 100.0,
            "exposure_s": 0.002,
        },
        "lens": {
            "focal_length_m": 0.1,
            "f_number": 16.0,
            "focus_distance_m": 20.0,
            "permissible_blur_px": 40.0,
        },
        "sensor": {"resolution_px": [2048, 2048], "pixel_pitch_m": 5.5e-6},
        "illumination": {
            "kind": "coaxial",
            "beam_splitter": "half_mirror",
            "radiance": 0.05,
            "background_radiance": 1e-4,
        },
        "mirrors": [
            {
                "name": "half_mirror",
                "kind": "beam_splitter",
                "center_m": [CAMERA[0], CAMERA[1], 0.15],
                "normal": [0.707107, 0.0, -0.707107],
                "size_m": [0.4, 0.4],
                "reflectance": 0.5,
                "transmittance": 0.5,
            },
            {
                "name": "plate_mirror",
                "kind": "plate_mirror",
                "center_m": [MIRROR_X_M, CAMERA[1], 0.15],
                "normal": [-0.707107, 0.0, 0.707107],
                "size_m": [0.6, 0.6],
                "reflectance": 0.95,
            },
        ],
        "structure": {
            "kind": "plate_girder",
            "length_m": 32.0,
            "width_m": SPACING_M + 3.4,
            "height_m": 1.5,
            "origin_m": [0.0, 0.0, 10.0],
            "material": "composite",
            "girders": 2,
            "girder_spacing_m": SPACING_M,
            "damping_ratio": 0.02,
        },
        "markers": markers,
        "load": {
            "kind": "traffic",
            "duration_s": 6.0,
            "vehicles": [
                {
                    "vehicle_class": "three_axle_truck",
                    "speed_m_s": 11.1,
                    "lane_x_m": -0.8,
                    "entry_time_s": 0.8,
                    "direction": 1,
                },
                {
                    "vehicle_class": "car",
                    "speed_m_s": 13.0,
                    "lane_x_m": 1.2,
                    "entry_time_s": 1.5,
                    "direction": -1,
                },
            ],
        },
    }
    return Scene.model_validate(data)


def _twin(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twin", *args], capture_output=True, text=True)


def _true_peaks(run: Path, rows: list[dict]) -> list[dict]:
    """Each large vehicle's measured peak beside the true one at its marker, in the same
    window [t − 2 s, t + 3 s] (twin.traffic.events.vehicle_effects)."""
    gt = np.load(run / "ground_truth.npz")
    ids = list(gt["marker_ids"])
    out = []
    for r in rows:
        t = float(r["time_s"])
        sel = (gt["times_s"] >= t - 2.0) & (gt["times_s"] <= t + 3.0)
        peak = r["peak_mm"] or None
        marker = int(r["peak_marker"]) if r["peak_marker"] else None
        truth = None
        if marker is not None:
            d = gt["marker_displacement_m"][sel, ids.index(marker), 1] * 1e3
            truth = float(d[np.argmax(np.abs(d))])
        out.append(
            {
                "time_s": t,
                "length_m": float(r["length_m"]),
                "marker": marker,
                "peak_mm": None if peak is None else float(peak),
                "true_peak_mm": truth,
                "error_percent": None if peak is None else 100 * (float(peak) - truth) / abs(truth),
                "reason": r["peak_reason"] or None,
            }
        )
    return out


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "two_girder")
    path = save_scene(scene(), out / "two_girder.toml")
    planned_path = out / "two_girder_planned.toml"
    p = _twin("plan", str(path), "--write", str(planned_path))
    console.print(f"twin plan: exit {p.returncode}")
    console.print(p.stdout[-1500:])
    if p.returncode != 0:  # the plan refuses: the run must refuse too
        r = _twin("run", str(path), "--out", str(out / "run"))
        console.print(f"twin run on the refused layout: exit {r.returncode}: {r.stderr[-400:]}")
        return
    from twin.scene import load_scene

    planned = load_scene(planned_path)
    run = out / "run"
    r = _twin("run", str(planned_path), "--out", str(run), "--spp", "1024", "--force")
    if r.returncode != 0:
        raise SystemExit(f"twin run failed: {r.stderr[-600:]}")
    console.print(r.stdout.strip().splitlines()[-1])
    summary = json.loads((run / "summary.json").read_text())
    pred = {m.id: m for m in predictions(planned)}
    rows = []
    for m in summary["markers"]:
        q = pred[m["marker"]]
        noise = q.noise_lateral_mm if m["axis"] == "lateral" else q.noise_vertical_mm
        planned_mm = float(np.hypot(noise, q.haze_mm or 0.0))
        frames = m["frames"] + m["flagged"]
        rows.append(
            {
                "marker": m["marker"],
                "axis": m["axis"],
                "valid_fraction": m["frames"] / frames,
                "planned_mm": planned_mm,
                "measured_mm": m["rmse_mm"],
                "ratio": None if m["rmse_mm"] is None else m["rmse_mm"] / planned_mm,
                "reason": m.get("reason"),
            }
        )
    write_csv(out / "two_girder.csv", rows)
    with (run / "large_vehicles.csv").open() as f:
        trucks = _true_peaks(run, list(csv.DictReader(f)))
    write_csv(out / "two_girder_vehicles.csv", trucks)
    ratios = np.array([r["ratio"] for r in rows if r["ratio"] is not None])
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for axis, mark in (("lateral", "o"), ("vertical", "s")):
        sub = [r for r in rows if r["axis"] == axis and r["ratio"] is not None]
        ax.loglog([r["planned_mm"] for r in sub], [r["measured_mm"] for r in sub], mark, label=axis)
    xs = np.array([min(r["planned_mm"] for r in rows) / 2, max(r["planned_mm"] for r in rows) * 2])
    ax.plot(xs, xs, "k-", lw=0.8)
    ax.fill_between(xs, xs / 2, xs * 2, color="0.9", label="0.5–2×")
    ax.set_xlabel("planned resolution (mm)")
    ax.set_ylabel("measured RMSE (mm)")
    ax.legend()
    ax.set_title("two-girder bridge: plan against run")
    save_figure(fig, out / "two_girder.png")
    low = min(r["valid_fraction"] for r in rows)
    console.print(
        f"{len(rows)} marker axes: valid in ≥ {100 * low:.1f} % of frames; measured/planned "
        f"{ratios.min():.2f}–{ratios.max():.2f} (median {np.median(ratios):.2f}, "
        f"{int(((ratios >= 0.5) & (ratios <= 2)).sum())} of {ratios.size} within 0.5–2×)"
    )
    for t in trucks:
        console.print(
            f"large vehicle at {t['time_s']:.2f} s ({t['length_m']:.1f} m): peak {t['peak_mm']} mm "
            f"at marker {t['marker']}, truth {t['true_peak_mm']:.3f} mm"
            + (f" ({t['error_percent']:+.1f} %)" if t["error_percent"] is not None else "")
            + (f" — {t['reason']}" if t["reason"] else "")
        )


if __name__ == "__main__":
    main()
