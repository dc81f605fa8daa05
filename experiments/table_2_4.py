"""Table 2.4: calculated slant-compensated scaling factors (Eqs. 2.6-2.7) against the thesis.

Usage: ``python experiments/table_2_4.py [--out DIR]`` → ``table_2_4.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.data import thesis_table
from twin.optics import perpendicular_scaling_factor, slant_scaling_factors

PITCH = 11.27e-3 / 2048  # sensor height / pixels, as Eq. (2.6) is written


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_2_4")
    table = thesis_table("table_2_4")
    df = np.array([float(r["frontal_mm"]) for r in table]) * 1e-3
    dv = np.array([float(r["vertical_mm"]) for r in table]) * 1e-3
    printed = np.array([float(r["sf_calculated_mm_per_px"]) for r in table])
    _, sf_v = slant_scaling_factors(df, 0.0, dv, 0.41, PITCH)
    perp = perpendicular_scaling_factor(np.hypot(df, dv), 0.41, PITCH)
    rows = [
        {
            "frontal_mm": float(a * 1e3),
            "vertical_mm": float(b * 1e3),
            "thesis_sf_mm_per_px": float(p),
            "twin_sf_mm_per_px": round(float(s * 1e3), 7),
            "difference_mm_per_px": float(s * 1e3 - p),
            "uncompensated_mm_per_px": round(float(c * 1e3), 7),
        }
        for a, b, p, s, c in zip(df, dv, printed, sf_v, perp, strict=True)
    ]
    write_csv(out / "table_2_4.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(df, printed, "o", label="thesis (calculated)")
    ax.plot(df, sf_v * 1e3, "-", label="Eq. 2.7 (twin)")
    ax.plot(df, perp * 1e3, "--", label="Eq. 2.6 without slant")
    ax.set_xlabel("frontal distance (m)")
    ax.set_ylabel("vertical scaling factor (mm/px)")
    ax.legend()
    save_figure(fig, out / "table_2_4.png")
    print_table("Table 2.4 — calculated scaling factors", rows)
    worst = max(abs(r["difference_mm_per_px"]) for r in rows)
    print(f"largest difference {worst:.2e} mm/px; wrote {out / 'table_2_4.csv'}")


if __name__ == "__main__":
    main()
