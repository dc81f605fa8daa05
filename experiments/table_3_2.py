"""Table 3.2: depth of field against permissible blur, thesis against Eqs. (3.1)-(3.3).

Usage: ``python experiments/table_3_2.py [--out DIR]`` → ``table_3_2.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from _common import output_dir, print_table, save_figure, write_csv

from twin.data import thesis_table
from twin.optics import depth_of_field, depth_of_field_exact

PITCH = 5.5e-6


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_3_2")
    rows = []
    for r in thesis_table("table_3_2"):
        f, d, px = float(r["focal_length_m"]), float(r["focus_distance_m"]), float(r["blur_px"])
        near, far, depth = (float(x) for x in depth_of_field(f, 32, d, px * PITCH))
        exact = [float(x) for x in depth_of_field_exact(f, 32, d, px * PITCH)]
        rows.append(
            {
                "setup": r["setup"],
                "blur_px": px,
                "thesis_near_m": float(r["near_m"]),
                "twin_near_m": round(near, 3),
                "thesis_far_m": float(r["far_m"]),
                "twin_far_m": round(far, 3),
                "thesis_depth_m": float(r["depth_m"]),
                "twin_depth_m": round(depth, 3),
                "exact_depth_m": round(exact[2], 3),
                "agrees": all(
                    round(a, 2) == float(r[k])
                    for a, k in ((near, "near_m"), (far, "far_m"), (depth, "depth_m"))
                ),
            }
        )
    write_csv(out / "table_3_2.csv", rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, setup in zip(axes, ("bridge_model", "actual_bridge"), strict=True):
        sub = [r for r in rows if r["setup"] == setup]
        x = range(len(sub))
        ax.bar([i - 0.2 for i in x], [r["thesis_depth_m"] for r in sub], 0.4, label="thesis")
        ax.bar([i + 0.2 for i in x], [r["twin_depth_m"] for r in sub], 0.4, label="Eq. 3.1")
        ax.set_xticks(list(x), [f"{r['blur_px']:g} px" for r in sub])
        ax.set_yscale("log")
        ax.set_ylabel("depth of field (m)")
        ax.set_title(setup.replace("_", " "))
        ax.legend()
    save_figure(fig, out / "table_3_2.png")
    print_table("Table 3.2 — thesis vs twin (errata: docs/errata.md E1, E2)", rows)
    print(f"wrote {out / 'table_3_2.csv'} and {out / 'table_3_2.png'}")


if __name__ == "__main__":
    main()
