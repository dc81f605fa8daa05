"""Fig. 3.4: apparent corner-cube diameter (Eq. 3.5) against distance.

(a) f = 410 mm, F/32, D = 9.3 m, Φ = 8 mm; (b) f = 800 mm, F/32, D = 50 m, Φ = 25 mm.
Usage: ``python experiments/fig_3_4.py [--out DIR]`` → ``fig_3_4.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.data import thesis_table
from twin.optics import apparent_diameter

PITCH = 5.5e-6
SETUPS = {
    "bridge_model": (0.41, 9.3, 0.008, (7.0, 12.0)),
    "actual_bridge": (0.8, 50.0, 0.025, (35.0, 65.0)),
}


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "fig_3_4")
    rows = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    printed = thesis_table("table_3_3")
    for ax, (setup, (f, dfoc, phi, span)) in zip(axes, SETUPS.items(), strict=True):
        d = np.linspace(*span, 201)
        pin = apparent_diameter(d, phi, f, 32, dfoc) / PITCH
        thin = apparent_diameter(d, phi, f, 32, dfoc, scale_model="thin_lens") / PITCH
        geo = f * phi / d / PITCH
        rows += [
            {
                "setup": setup,
                "distance_m": float(a),
                "diameter_px": float(b),
                "thin_lens_px": float(c),
                "geometric_px": float(g),
            }
            for a, b, c, g in zip(d, pin, thin, geo, strict=True)
        ]
        ax.plot(d, pin, label="Eq. 3.5 (f/d scale)")
        ax.plot(d, thin, "--", label="thin lens (v/d scale)")
        ax.plot(d, geo, ":", label="geometric image fΦ/d")
        pts = [r for r in printed if r["setup"] == setup]
        ax.plot(
            [float(r["distance_m"]) for r in pts],
            [float(r["diameter_px"]) for r in pts],
            "ko",
            label="Table 3.3 (thesis)",
        )
        ax.set_xlabel("distance (m)")
        ax.set_ylabel("apparent diameter (px)")
        ax.set_title(f"{setup.replace('_', ' ')}: Φ = {phi * 1e3:g} mm, D = {dfoc:g} m")
        ax.legend(fontsize=7)
    write_csv(out / "fig_3_4.csv", rows)
    save_figure(fig, out / "fig_3_4.png")
    ends = [r for r in rows if r["distance_m"] in (7.0, 9.3, 12.0, 35.0, 50.0, 65.0)]
    print_table("Fig. 3.4 at the ends and at the focus distance", ends)
    print(f"wrote {out / 'fig_3_4.csv'} and {out / 'fig_3_4.png'}")


if __name__ == "__main__":
    main()
