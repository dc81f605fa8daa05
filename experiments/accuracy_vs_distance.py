"""Accuracy against distance, 5–300 m, with and without heat haze (the planner's figures).

The thesis camera (f = 410 mm, F/32, 5.5 µm pixels) looking along its axis at a corner
cube sized with distance (8 mm at 9.3 m, so every image is ~64 px) and focused on it; the
planner's predicted resolution per axis — the centroid's scatter times the scaling factor,
and the turbulence's image motion (per-axis G-tilt, Kolmogorov, constant Cn²) in
quadrature — for no atmosphere and for night (Cn² = 1e-16), overcast (1e-15) and sunny
asphalt (1e-13 m^-2/3). experiments/haze_static.py checks the haze term by rendering.
Usage: ``python experiments/accuracy_vs_distance.py [--out DIR]`` → ``accuracy_vs_distance
.csv`` (distance_m, condition, cn2_m23, noise_mm, haze_mm, resolution_mm) and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import console, output_dir, print_table, save_figure, write_csv

from twin.plan.planner import predictions
from twin.scene import load_scene
from twin.scene.atmosphere_models import CONDITIONS_CN2, Atmosphere
from twin.validate.virtual import single_marker_scene

DISTANCES_M = np.geomspace(5.0, 300.0, 14)


def scene_at(distance_m: float, cn2: float | None):
    base = load_scene("cc_truss")
    mk = base.markers[4].model_copy(update={"diameter_m": 0.008 * distance_m / 9.3})
    sc = single_marker_scene(base, mk, float(distance_m), focus_distance_m=float(distance_m))
    atm = None if cn2 is None else Atmosphere(cn2_m23=cn2)
    return sc.model_copy(update={"atmosphere": atm})


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "accuracy_vs_distance")
    conditions = {"none": None, **CONDITIONS_CN2}
    rows = []
    for name, cn2 in conditions.items():
        for d in DISTANCES_M:
            p = predictions(scene_at(d, cn2))[0]
            rows.append(
                {
                    "distance_m": round(float(d), 3),
                    "condition": name,
                    "cn2_m23": cn2 if cn2 is not None else 0.0,
                    "noise_mm": p.noise_resolution_mm,
                    "haze_mm": p.haze_mm,
                    "resolution_mm": p.resolution_mm,
                }
            )
    write_csv(out / "accuracy_vs_distance.csv", rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, style in zip(conditions, ("k-", "C0-", "C1-", "C3-"), strict=True):
        sub = [r for r in rows if r["condition"] == name]
        label = name if name == "none" else f"{name} (Cn² {conditions[name]:g})"
        ax.loglog(
            [r["distance_m"] for r in sub], [r["resolution_mm"] for r in sub], style, label=label
        )
    ax.set_xlabel("distance (m)")
    ax.set_ylabel("predicted resolution per axis (mm)")
    ax.set_title("f = 410 mm, F/32: tracking scatter and heat haze", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out / "accuracy_vs_distance.png")
    picks = [
        r
        for r in rows
        if r["distance_m"] in (DISTANCES_M[0].round(3), DISTANCES_M[7].round(3), 300.0)
    ]
    print_table("Predicted resolution (mm) at 5, ~46 and 300 m", picks)
    for name in CONDITIONS_CN2:
        sub = [r for r in rows if r["condition"] == name and r["haze_mm"] > r["noise_mm"]]
        where = f"from {sub[0]['distance_m']:g} m on" if sub else "nowhere up to 300 m"
        console.print(f"{name}: heat haze dominates the tracking scatter {where}")
    console.print(f"wrote {out / 'accuracy_vs_distance.csv'} and .png")


if __name__ == "__main__":
    main()
