"""Fig. 3.3: depth-of-field near and far limits against permissible blur.

(a) f = 410 mm, F/32, D = 9.3 m (bridge model); (b) f = 800 mm, F/32, D = 50 m.
Usage: ``python experiments/fig_3_3.py [--out DIR]`` → ``fig_3_3.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.data import thesis_table
from twin.optics import depth_of_field, depth_of_field_exact

PITCH = 5.5e-6
SETUPS = {"bridge_model": (0.41, 9.3), "actual_bridge": (0.8, 50.0)}


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "fig_3_3")
    blur_px = np.arange(1, 61, dtype=float)
    rows = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    printed = thesis_table("table_3_2")
    for ax, (setup, (f, d)) in zip(axes, SETUPS.items(), strict=True):
        near, far, _ = depth_of_field(f, 32, d, blur_px * PITCH)
        en, ef, _ = depth_of_field_exact(f, 32, d, blur_px * PITCH)
        rows += [
            {
                "setup": setup,
                "blur_px": float(b),
                "near_m": float(n),
                "far_m": float(x),
                "near_exact_m": float(a),
                "far_exact_m": float(c),
            }
            for b, n, x, a, c in zip(blur_px, near, far, en, ef, strict=True)
        ]
        ax.plot(blur_px, near, label="near limit (Eq. 3.2)")
        ax.plot(blur_px, far, label="far limit (Eq. 3.3)")
        ax.plot(blur_px, en, ":", color="C0", label="near, exact thin lens")
        ax.plot(blur_px, ef, ":", color="C1", label="far, exact thin lens")
        pts = [r for r in printed if r["setup"] == setup]
        ax.plot(
            [float(r["blur_px"]) for r in pts],
            [float(r["near_m"]) for r in pts],
            "ko",
            label="Table 3.2 (thesis)",
        )
        ax.plot([float(r["blur_px"]) for r in pts], [float(r["far_m"]) for r in pts], "ko")
        ax.axhline(d, color="grey", lw=0.5)
        ax.set_yscale("log")
        ax.set_xlabel("permissible blur ε (px)")
        ax.set_ylabel("distance (m)")
        ax.set_title(f"{setup.replace('_', ' ')}: f = {f * 1e3:g} mm, F/32, D = {d:g} m")
        ax.legend(fontsize=7)
    write_csv(out / "fig_3_3.csv", rows)
    save_figure(fig, out / "fig_3_3.png")
    pick = [r for r in rows if r["blur_px"] in (1.0, 10.0, 40.0)]
    print_table("Fig. 3.3 at the Table 3.2 blur values", pick)
    print(f"wrote {out / 'fig_3_3.csv'} and {out / 'fig_3_3.png'}")


if __name__ == "__main__":
    main()
