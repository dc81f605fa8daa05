"""Accuracy against blur and distance: the study the twin exists for.

A Ø 8 mm corner cube on the optical axis of the thesis camera (f = 410 mm, 5.5 µm) at
5–60 m, F/11, F/22 or F/32, focused at 9.3 m (the thesis setting) or on the marker; it
moves vertically by 0.5 mm·sin over 40 frames, rendered (Mitsuba), read out with noise
(illuminator dimmed as (F/32)² so the peak stays near 120 DN), tracked (θ = 10) and
converted with the camera's scaling factor. Reported per case: blur (Eq. 3.4), apparent
diameter (measured, thin-lens prediction, Eq. 3.5), RMSE of the tracked displacement.
Usage: ``python experiments/accuracy_map.py [--out DIR] `` → CSV + PNG (maps).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.backend import load_mitsuba
from twin.optics.dof import apparent_diameter, blur_diameter, depth_of_field
from twin.optics.psf import binarised_diameter
from twin.optics.view import camera_model
from twin.scene import load_scene
from twin.validate.score import MIN_SCORED_FRACTION
from twin.validate.virtual import measure_positions, single_marker_scene

DISTANCES = (5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0)
F_NUMBERS = (11.0, 22.0, 32.0)
AMPLITUDE_M = 0.5e-3


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "accuracy_map")
    mi = load_mitsuba("llvm_ad_mono")
    base = load_scene("cc_truss")
    marker = base.markers[4]
    t = np.arange(40)
    motion = np.zeros((40, 3))
    motion[:, 1] = AMPLITUDE_M * np.sin(2 * np.pi * t / 20)
    rows = []
    pitch = base.sensor.pixel_pitch_m
    for focus_mode in ("9.3 m", "on marker"):
        for fnum in F_NUMBERS:
            for d in DISTANCES:
                focus = 9.3 if focus_mode == "9.3 m" else d
                sc = single_marker_scene(base, marker, d, f_number=fnum, focus_distance_m=focus)
                ill = sc.illumination.model_copy(update={"radiance": (fnum / 32) ** 2})
                sc = sc.model_copy(update={"illumination": ill})
                vt = measure_positions(mi, sc, sc.markers[0], motion, spp=64, seed=int(d * 10))
                sf = camera_model(sc).scaling_factor(sc.markers[0].position_m, [0, 1, 0])
                tracked = -(vt.tracked_px[:, 1] - vt.tracked_px[0, 1]) * sf  # image v is down
                true = motion[:, 1] - motion[0, 1]
                err = tracked - true
                valid = int(np.isfinite(err).sum())
                # no figure from the part of a record that survived (twin.validate.score)
                scored = err if valid >= MIN_SCORED_FRACTION * len(err) else np.full(1, np.nan)
                blur = float(blur_diameter(d, 0.41, fnum, focus)) / pitch
                geo = 0.41 * 0.008 / d / pitch
                try:  # θ relative to a ~120 DN plateau; NaN when the blurred peak falls below
                    thin = binarised_diameter(geo / 2, blur / 2, (9.5 - 2) / (120.0 - 2))
                except ValueError:
                    thin = float("nan")
                near, far, _ = depth_of_field(0.41, fnum, focus, 40 * pitch)
                rows.append(
                    {
                        "focus": focus_mode,
                        "f_number": fnum,
                        "distance_m": d,
                        "blur_px": round(blur, 2),
                        "in_dof_40px": bool(near <= d <= far),
                        "diameter_px": round(float(np.nanmean(vt.diameter_px)), 2),
                        "thin_lens_px": round(float(thin), 2),
                        "eq_3_5_px": round(
                            float(apparent_diameter(d, 0.008, 0.41, fnum, focus)) / pitch, 2
                        ),
                        "peak_dn": int(vt.peak_dn.max()),
                        "valid_frames": valid,
                        "rmse_mm": round(float(np.sqrt(np.nanmean(scored**2)) * 1e3), 5),
                        "rmse_px": round(float(np.sqrt(np.nanmean(scored**2)) / sf), 4),
                    }
                )
    write_csv(out / "accuracy_map.csv", rows)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, mode in zip(axes, ("9.3 m", "on marker"), strict=True):
        grid = np.array(
            [
                [
                    next(
                        r["rmse_mm"]
                        for r in rows
                        if r["focus"] == mode and r["f_number"] == f and r["distance_m"] == d
                    )
                    for d in DISTANCES
                ]
                for f in F_NUMBERS
            ]
        )
        im = ax.imshow(grid * 1e3, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(DISTANCES)), [f"{d:g}" for d in DISTANCES])
        ax.set_yticks(range(len(F_NUMBERS)), [f"F/{f:g}" for f in F_NUMBERS])
        ax.set_xlabel("marker distance (m)")
        ax.set_title(f"RMSE (µm) of a 0.5 mm motion, focus {mode}")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                ax.text(
                    j, i, f"{grid[i, j] * 1e3:.0f}", ha="center", va="center", color="w", fontsize=7
                )
        fig.colorbar(im, ax=ax)
    save_figure(fig, out / "accuracy_map.png")
    print_table("Accuracy map: tracked RMSE of a 0.5 mm vertical motion", rows)
    print(f"wrote {out / 'accuracy_map.csv'} and {out / 'accuracy_map.png'}")


if __name__ == "__main__":
    main()
