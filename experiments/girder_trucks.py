"""Field girder (ch. 4): first bending frequency and peak mid-span deflection of every
Table 4.2 truck at 40 km/h, against the AASHTO limits of Table 4.1 (span/800, span/1000).

Usage: ``python experiments/girder_trucks.py [--out DIR]`` → ``girder_trucks.csv`` and
``.png``. The thesis measured at most 6.944 mm (M4) under normal traffic.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from _common import output_dir, print_table, save_figure, write_csv

from twin.data.vehicles import TABLE_4_2
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes
from twin.structure.deflection import crossing_deflection, deflection_limit_m


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "girder_trucks")
    sc = load_scene("field_girder")
    model = build_model(sc)
    basis = scene_modes(sc, model)
    span = sc.structure.length_m
    f1 = float(basis.frequencies_hz[basis.first("vertical")])
    lim800 = deflection_limit_m(span, "steel, aluminium or concrete", "vehicular")
    lim1000 = deflection_limit_m(span, "steel, aluminium or concrete", "compound")
    node = model.node("girder_1_10")
    rows = []
    for cls in TABLE_4_2.values():
        res = crossing_deflection(
            model,
            basis,
            cls,
            speed_m_s=40 / 3.6,
            lane_x_m=2.3,
            node=node,
            span_start_z_m=sc.structure.origin_m[2],
            span_m=span,
        )
        rows.append(
            {
                "truck": cls.name,
                "gross_t": cls.gross_t,
                "axles": len(cls.axle_offsets_m),
                "peak_deflection_mm": round(res.peak_deflection_m * 1e3, 3),
                "span_800_mm": round(lim800 * 1e3, 2),
                "span_1000_mm": round(lim1000 * 1e3, 2),
                "passes_span_1000": res.peak_deflection_m <= lim1000,
            }
        )
    write_csv(out / "girder_trucks.csv", rows)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.bar(range(len(rows)), [r["peak_deflection_mm"] for r in rows])
    ax.axhline(lim800 * 1e3, color="C1", label="span/800 (vehicular)")
    ax.axhline(lim1000 * 1e3, color="C3", label="span/1000 (compound)")
    ax.axhline(6.944, color="k", ls=":", label="thesis: largest measured (M4)")
    ax.set_xticks(
        range(len(rows)),
        [r["truck"].replace("_", " ") for r in rows],
        rotation=60,
        ha="right",
        fontsize=7,
    )
    ax.set_ylabel("peak mid-span deflection (mm)")
    ax.set_title(f"25 m girder, first bending mode {f1:.2f} Hz, trucks at 40 km/h")
    ax.legend(fontsize=7)
    save_figure(fig, out / "girder_trucks.png")
    print_table(f"Table 4.2 trucks at 40 km/h on the 25 m girder (f1 = {f1:.3f} Hz)", rows)
    print(f"wrote {out / 'girder_trucks.csv'} and {out / 'girder_trucks.png'}")


if __name__ == "__main__":
    main()
