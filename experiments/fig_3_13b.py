"""Fig. 3.13: image displacement of a 10 mm stage motion and scaling factor against the
optical path length, for the 18 markers of the dual-side scene.

The thesis measured 104.8 → 63.5 px and 0.095 → 0.158 mm/px over 7.095–11.729 m.
Usage: ``python experiments/fig_3_13b.py [--out DIR]`` → ``fig_3_13b.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from _common import output_dir, print_table, save_figure, write_csv

from twin.optics import ScaleLookup
from twin.optics.layout import scene_layout
from twin.scene import load_scene
from twin.scene.models import Scene


def _thin_lens(scene: Scene) -> Scene:
    lens = scene.lens.model_copy(update={"scale_model": "thin_lens"})
    return scene.model_copy(update={"lens": lens})


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "fig_3_13b")
    scene = load_scene("dual_side_truss")
    pin = scene_layout(scene).markers
    thin = scene_layout(_thin_lens(scene)).markers
    rows = [
        {
            "id": p.id,
            "side": p.side,
            "optical_path_m": round(p.optical_path_m, 4),
            "px_per_10mm": round(10.0 / p.sf_vertical_mm_per_px, 2),
            "sf_eq_2_7_mm_per_px": round(p.sf_vertical_mm_per_px, 5),
            "sf_projection_mm_per_px": round(p.sf_vertical_projection_mm_per_px, 5),
            "sf_thin_lens_mm_per_px": round(t.sf_vertical_mm_per_px, 5),
        }
        for p, t in zip(pin, thin, strict=True)
    ]
    write_csv(out / "fig_3_13b.csv", rows)
    lut = ScaleLookup.from_points(
        [r["optical_path_m"] for r in rows], [r["sf_eq_2_7_mm_per_px"] * 1e-3 for r in rows]
    )
    a, b = lut.coefficients
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for side, mk in (("right", "o"), ("left", "s")):
        sub = [r for r in rows if r["side"] == side]
        d = [r["optical_path_m"] for r in sub]
        ax1.plot(d, [r["px_per_10mm"] for r in sub], mk, label=f"{side} side")
        ax2.plot(d, [r["sf_eq_2_7_mm_per_px"] for r in sub], mk, label=f"{side} (Eq. 2.7)")
        ax2.plot(
            d,
            [r["sf_thin_lens_mm_per_px"] for r in sub],
            mk,
            mfc="none",
            label=f"{side} (thin lens)",
        )
    ax1.plot([7.095, 11.729], [104.8, 63.5], "k*", ms=10, label="thesis, measured")
    ax2.plot([7.095, 11.729], [0.095, 0.158], "k*", ms=10, label="thesis, measured")
    ax1.set_ylabel("image displacement of 10 mm (px)")
    ax2.set_ylabel("scaling factor (mm/px)")
    ax2.set_title(f"look-up s(D) = {a * 1e3:.5f} + {b * 1e3:.5f}·D/m mm/px (Eq. 3.12)", fontsize=9)
    for ax in (ax1, ax2):
        ax.set_xlabel("optical path length (m)")
        ax.legend(fontsize=7)
    save_figure(fig, out / "fig_3_13b.png")
    print_table("Fig. 3.13 — dual-side scene (thesis: 104.8 → 63.5 px, 0.095 → 0.158 mm/px)", rows)
    print(f"look-up table s(D) = {a * 1e3:.5f} + {b * 1e3:.5f}·D mm/px (D in m)")
    print(f"wrote {out / 'fig_3_13b.csv'} and {out / 'fig_3_13b.png'}")


if __name__ == "__main__":
    main()
