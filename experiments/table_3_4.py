"""Table 3.4 (and Tables 2.2, 2.5): first vertical and lateral frequencies of the truss.

Calibrates the unknowns of the truss model — non-structural mass, joint slip (EA factor)
and an equivalent lower-plane bracing — by least squares against Table 3.4 (8/6/4/2
plates, ch. 3 truss 0.18 × 0.30 m), then reports the ch. 2 truss (0.21 × 0.33 m) with the
same calibration beside Tables 2.2 (deckless) and 2.5 (full deck) as predictions.
Usage: ``python experiments/table_3_4.py [--out DIR]`` → ``table_3_4.csv`` and ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv
from scipy.optimize import least_squares

from twin.data import table_3_4
from twin.structure.generators import TrussOptions, warren_truss
from twin.structure.modes import modal_analysis

THESIS_3_4 = table_3_4()  # plates → (vertical, lateral) Hz, twin/data/table_3_4.csv
THESIS_CH2 = {
    "Table 2.2 (LED, deckless)": (0, 19.6875, 8.6133),
    "Table 2.5 (corner cube, full deck)": (8, 9.9, 15.6),
}


def first_frequencies(plates: int, opts: TrussOptions, height=0.18, width=0.30):
    basis = modal_analysis(
        warren_truss(height_m=height, width_m=width, deck_plates=plates, options=opts), 20
    )
    f = basis.frequencies_hz
    return float(f[basis.first("vertical")]), float(f[basis.first("lateral")])


def options(x: np.ndarray) -> TrussOptions:
    mass, axial, brace = np.exp(x)
    return TrussOptions(
        added_mass_kg=float(mass),
        joint_axial_factor=float(min(axial, 1.0)),
        lateral_bracing_area_m2=float(brace),
    )


def residuals(x: np.ndarray) -> np.ndarray:
    res = []
    for plates, (v, lat) in THESIS_3_4.items():
        fv, fl = first_frequencies(plates, options(x))
        res += [np.log(fv / v), np.log(fl / lat)]
    return np.array(res)


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_3_4")
    fit = least_squares(
        residuals,
        x0=np.log([10.0, 0.6, 2e-6]),
        diff_step=1e-3,
        bounds=(np.log([0.1, 0.05, 1e-9]), np.log([100.0, 1.0, 1e-3])),
    )
    opts = options(fit.x)
    rows = []
    for plates, (v, lat) in THESIS_3_4.items():
        fv, fl = first_frequencies(plates, opts)
        rows.append(
            {
                "case": f"Table 3.4, {plates} plates",
                "thesis_vertical_hz": v,
                "twin_vertical_hz": round(fv, 3),
                "thesis_lateral_hz": lat,
                "twin_lateral_hz": round(fl, 3),
            }
        )
    for case, (plates, v, lat) in THESIS_CH2.items():
        fv, fl = first_frequencies(plates, opts, height=0.21, width=0.33)
        rows.append(
            {
                "case": case,
                "thesis_vertical_hz": v,
                "twin_vertical_hz": round(fv, 3),
                "thesis_lateral_hz": lat,
                "twin_lateral_hz": round(fl, 3),
            }
        )
    write_csv(out / "table_3_4.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    n = [8, 6, 4, 2]
    ax.plot(n, [r["thesis_vertical_hz"] for r in rows[:4]], "ko", label="thesis vertical")
    ax.plot(n, [r["twin_vertical_hz"] for r in rows[:4]], "C0-s", label="twin vertical")
    ax.plot(n, [r["thesis_lateral_hz"] for r in rows[:4]], "k^", label="thesis lateral")
    ax.plot(n, [r["twin_lateral_hz"] for r in rows[:4]], "C1-^", label="twin lateral")
    ax.set_xlabel("deck plates")
    ax.set_ylabel("first frequency (Hz)")
    ax.legend(fontsize=8)
    save_figure(fig, out / "table_3_4.png")
    print_table("First vertical / lateral frequencies: thesis vs calibrated truss model", rows)
    print(
        f"calibrated: added_mass_kg = {opts.added_mass_kg:.3f}, joint_axial_factor = "
        f"{opts.joint_axial_factor:.4f}, lateral_bracing_area_m2 = "
        f"{opts.lateral_bracing_area_m2:.4e} (rms log error {np.sqrt(np.mean(fit.fun**2)):.4f})"
    )
    print(f"wrote {out / 'table_3_4.csv'} and {out / 'table_3_4.png'}")


if __name__ == "__main__":
    main()
