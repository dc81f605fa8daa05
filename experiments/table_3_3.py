"""Table 3.3: apparent marker diameter (Eq. 3.5), thesis against the twin.

Usage: ``python experiments/table_3_3.py [--out DIR]`` → ``table_3_3.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from _common import output_dir, print_table, save_figure, write_csv

from twin.data import thesis_table
from twin.optics import apparent_diameter

PITCH = 5.5e-6


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_3_3")
    rows = []
    for r in thesis_table("table_3_3"):
        f, dfoc = float(r["focal_length_m"]), float(r["focus_distance_m"])
        phi = float(r["marker_diameter_m"])
        d = float(r["distance_m"])
        got = float(apparent_diameter(d, phi, f, 32, dfoc))
        at_focus = float(apparent_diameter(dfoc, phi, f, 32, dfoc))
        rows.append(
            {
                "setup": r["setup"],
                "row": r["row"],
                "distance_m": d,
                "thesis_px": float(r["diameter_px"]),
                "twin_px": round(got / PITCH, 2),
                "twin_mm": round(got * 1e3, 4),
                "twin_at_focus_px": round(at_focus / PITCH, 2),
                "agrees": round(got / PITCH, 1) == float(r["diameter_px"]),
            }
        )
    write_csv(out / "table_3_3.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    labels = [f"{r['setup'].split('_')[0]} {r['row']}" for r in rows]
    x = range(len(rows))
    ax.bar([i - 0.27 for i in x], [r["thesis_px"] for r in rows], 0.27, label="thesis")
    ax.bar(list(x), [r["twin_px"] for r in rows], 0.27, label="Eq. 3.5 at the marker")
    ax.bar(
        [i + 0.27 for i in x],
        [r["twin_at_focus_px"] for r in rows],
        0.27,
        label="Eq. 3.5 at the focus distance",
    )
    ax.set_xticks(list(x), labels, rotation=15)
    ax.set_ylabel("apparent diameter (px)")
    ax.legend(fontsize=8)
    save_figure(fig, out / "table_3_3.png")
    print_table("Table 3.3 — 'furthest' rows are the diameters at the focus distance (E3)", rows)
    print(f"wrote {out / 'table_3_3.csv'} and {out / 'table_3_3.png'}")


if __name__ == "__main__":
    main()
