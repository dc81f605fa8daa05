"""Table 3.4 (and Tables 2.2, 2.5): first vertical and lateral frequencies of the truss.

Model updating (``twin.analysis.updating.calibrate_cases``, the engine of ``twin
calibrate``) fits the truss's unknowns — non-structural mass, joint slip (EA factor) and
an equivalent lower-plane bracing — to Table 3.4's vertical column and its full-deck
lateral frequency at once: the dual-side truss scene (ch. 3, 0.18 × 0.30 m) with 8, 6, 4
and 2 plates is one case each, every thesis frequency a measured mode with its direction
(the thesis gives no shape), paired to the nearest FE mode of that kind. The other three
lateral cells are predictions; the lateral column is the first sway mode (lateral or
torsional, :func:`first_frequencies`). A second fit leaves the 4-plate case out and
predicts its vertical frequency (the row "held out of the fit"). The ch. 2 truss (0.21 ×
0.33 m) with the same calibration is then set beside Tables 2.2 (deckless) and 2.5 (full
deck) as predictions. ``experiments/table_3_4_plates.py`` shows why no plate model fits
the lateral column. Usage: ``python experiments/table_3_4.py [--out DIR]`` →
``table_3_4.csv``, ``.png``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
from _common import console, output_dir, print_table, save_figure, write_csv

from twin.analysis.updating import MeasuredMode, Parameter, calibrate_cases
from twin.data import table_3_4
from twin.scene.io import load_scene
from twin.structure.build import build_model, scene_modes

THESIS_3_4 = table_3_4()  # plates → (vertical, lateral) Hz, twin/data/table_3_4.csv
THESIS_CH2 = {
    "Table 2.2 (LED, deckless)": (0, 19.6875, 8.6133),
    "Table 2.5 (corner cube, full deck)": (8, 9.9, 15.6),
}
#: The fitted unknowns and their bounds; the start is deliberately not the scenes'
#: calibration (what the fit recovers is the answer, not where it began).
PARAMS = [
    Parameter("added_mass_kg", 0.0, 20.0),
    Parameter("joint_axial_factor", 0.05, 1.0),
    Parameter("lateral_bracing_area_m2", 0.0, 1e-5),
]
START = {"added_mass_kg": 10.0, "joint_axial_factor": 0.6, "lateral_bracing_area_m2": 2.0e-6}


def truss_scene(plates: int, **structure):
    """The dual-side truss scene with ``plates`` deck plates and structure fields set."""
    scene = load_scene("scenes/dual_side_truss.toml")
    st = scene.structure.model_copy(update={"deck_plates": plates, **structure})
    return scene.model_copy(update={"structure": st})


def first_frequencies(scene) -> tuple[float, float]:
    """The lowest FE vertical mode and the first sway mode — the lowest lateral *or*
    torsional one: the truss's first two sway modes are lateral–torsional mixtures whose
    larger share (hence the classifier's kind) changes with the plates, so the first sway
    mode is the one set beside the thesis's lateral channel (the one definition of
    ``twin_lateral_hz`` here and in docs/structure.md)."""
    basis = scene_modes(scene, build_model(scene), n_modes=20)
    f = basis.frequencies_hz
    sway = min(i for i, k in enumerate(basis.kinds) if k in ("lateral", "torsional"))
    return float(f[basis.first("vertical")]), float(f[sway])


#: The plate count left out of the hold-out fit: its vertical frequency is predicted by
#: the parameters fitted to the other three (and the full-deck lateral).
HELD_OUT = 4


def fit(plate_counts) -> tuple:
    """The three unknowns fitted to Table 3.4's vertical frequencies at ``plate_counts``
    and its full-deck lateral frequency (the lateral column's trend is left as a
    prediction: experiments/table_3_4_plates.py, no plate model gives it)."""
    cases = [
        (
            truss_scene(plates, **START),
            [MeasuredMode(v, direction="vertical")]
            + ([MeasuredMode(lat, direction="lateral")] if plates == 8 else []),
        )
        for plates, (v, lat) in THESIS_3_4.items()
        if plates in plate_counts
    ]
    cal = calibrate_cases(cases, PARAMS)
    return cal, dict(zip([p.name for p in PARAMS], cal.values, strict=True))


def _row(case: str, v: float, lat: float, fv: float, fl: float) -> dict:
    return {
        "case": case,
        "thesis_vertical_hz": v,
        "twin_vertical_hz": round(fv, 3),
        "vertical_error_percent": round(100 * (fv / v - 1), 2),
        "thesis_lateral_hz": lat,
        "twin_lateral_hz": round(fl, 3),
        "lateral_error_percent": round(100 * (fl / lat - 1), 2),
    }


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "table_3_4")
    with console.status("fitting 3 parameters to 5 frequencies (4 truss models) …"):
        cal, fitted = fit(THESIS_3_4)
    with console.status(f"fitting again without the {HELD_OUT}-plate case …"):
        _, partial = fit([p for p in THESIS_3_4 if p != HELD_OUT])
    rows = []
    for plates, (v, lat) in THESIS_3_4.items():
        rows.append(_row(f"Table 3.4, {plates} plates", v, lat, *first_frequencies(
            truss_scene(plates, **fitted))))  # fmt: skip
    for case, (plates, v, lat) in THESIS_CH2.items():
        scene = truss_scene(plates, **fitted, height_m=0.21, width_m=0.33)
        rows.append(_row(case + ", prediction", v, lat, *first_frequencies(scene)))
    v, lat = THESIS_3_4[HELD_OUT]
    held = first_frequencies(truss_scene(HELD_OUT, **partial))
    rows.append(_row(f"Table 3.4, {HELD_OUT} plates, held out of the fit", v, lat, *held))
    write_csv(out / "table_3_4.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    n = list(THESIS_3_4)
    ax.plot(n, [r["thesis_vertical_hz"] for r in rows[:4]], "ko", label="thesis vertical")
    ax.plot(n, [r["twin_vertical_hz"] for r in rows[:4]], "C0-s", label="twin vertical")
    ax.plot([HELD_OUT], [rows[-1]["twin_vertical_hz"]], "C2D", label="twin vertical, held out")
    ax.plot(n, [r["thesis_lateral_hz"] for r in rows[:4]], "k^", label="thesis lateral")
    ax.plot(n, [r["twin_lateral_hz"] for r in rows[:4]], "C1-^", label="twin first sway")
    ax.set_xlabel("deck plates")
    ax.set_ylabel("first frequency (Hz)")
    ax.legend(fontsize=8)
    save_figure(fig, out / "table_3_4.png")
    print_table("First vertical / lateral frequencies: thesis vs calibrated truss model", rows)
    for p, v, sd, ok in zip(cal.params, cal.values, cal.std, cal.identifiable, strict=True):
        state = f"± {sd:.3g}" if ok else "not identified (kept at the start)"
        console.print(f"{p.name} = {v:.5g} {state}")
    worst = max(
        abs(r[k]) for r in rows[:4] for k in ("vertical_error_percent", "lateral_error_percent")
    )
    console.print(
        f"worst Table 3.4 cell {worst:.2f} %; the {HELD_OUT}-plate vertical predicted from the "
        f"other cases: {rows[-1]['vertical_error_percent']:+.2f} %; "
        f"wrote {out / 'table_3_4.csv'} and .png"
    )


if __name__ == "__main__":
    main()
