"""The optics core against the thesis's printed numbers (and its errata).

Values come from ``twin/data/*.csv`` (transcribed from the thesis); every erratum asserted
here is explained in ``docs/errata.md``.
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.data import thesis_table
from twin.optics import (
    apparent_diameter,
    depth_of_field,
    perpendicular_scaling_factor,
    slant_scaling_factors,
)

PITCH = 5.5e-6
F_NUMBER = 32.0

# Cells of Table 3.2 that do not follow from Eqs. (3.1)-(3.3): (setup, blur_px, column) ->
# the correct value at the printed precision.
TABLE_3_2_ERRATA = {
    ("bridge_model", 1, "near_m"): 9.21,
    ("bridge_model", 1, "far_m"): 9.39,
    ("bridge_model", 1, "depth_m"): 0.18,
    ("actual_bridge", 1, "near_m"): 49.32,
    ("actual_bridge", 1, "far_m"): 50.70,
    ("actual_bridge", 1, "depth_m"): 1.38,
    ("actual_bridge", 10, "far_m"): 57.97,
}


def _table_3_2_cells():
    for row in thesis_table("table_3_2"):
        for col in ("near_m", "far_m", "depth_m"):
            yield pytest.param(row, col, id=f"{row['setup']}-{row['blur_px']}px-{col}")


@pytest.mark.parametrize(("row", "col"), list(_table_3_2_cells()))
def test_table_3_2(row, col):
    f, d, px = float(row["focal_length_m"]), float(row["focus_distance_m"]), int(row["blur_px"])
    near, far, depth = depth_of_field(f, F_NUMBER, d, px * PITCH)
    got = round(float({"near_m": near, "far_m": far, "depth_m": depth}[col]), 2)
    key = (row["setup"], px, col)
    if key in TABLE_3_2_ERRATA:
        assert got == TABLE_3_2_ERRATA[key]
        assert got != float(row[col])
    else:
        assert got == float(row[col])


def test_table_3_2_one_pixel_column_used_5_micrometres():
    """The erratum's explanation: the 1-px column reproduces with ε = 5.0 µm, not 5.5 µm."""
    for row in thesis_table("table_3_2"):
        if row["blur_px"] != "1":
            continue
        near, far, depth = depth_of_field(
            float(row["focal_length_m"]), F_NUMBER, float(row["focus_distance_m"]), 5.0e-6
        )
        assert [round(float(x), 2) for x in (near, far, depth)] == [
            float(row["near_m"]),
            float(row["far_m"]),
            float(row["depth_m"]),
        ]


def test_depth_of_field_gain_factors():
    """§3.2.3 prints 11.1×/51.9× and 11.2×/63.1×; Eqs. (3.1)-(3.3) give 10.1×/47.1× and
    10.2×/57.3× (the printed ones divide by the 5-µm depth of the 1-px column)."""
    gains = {}
    for f, d in ((0.41, 9.3), (0.8, 50.0)):
        base = depth_of_field(f, F_NUMBER, d, PITCH)[2]
        gains[f] = [
            round(float(depth_of_field(f, F_NUMBER, d, px * PITCH)[2] / base), 1) for px in (10, 40)
        ]
    assert gains == {0.41: [10.1, 47.1], 0.8: [10.2, 57.3]}


def test_led_experiment_depth_of_field():
    """§2.3.1: f = 410 mm, F/32, D = 9.3 m, 22 px gives a depth of field of 4.178 m."""
    depth = depth_of_field(0.41, F_NUMBER, 9.3, 22 * 11.27e-3 / 2048)[2]
    assert float(depth) == pytest.approx(4.178, abs=5e-4)
    near, far, _ = depth_of_field(0.41, F_NUMBER, 9.3, 22 * PITCH)
    # ... which does not reach the closest LED at 7.3 m (docs/errata.md).
    assert 7.65 < float(near) < 7.67 and 11.83 < float(far) < 11.84


def test_table_3_1_pixel_resolution():
    c_model = perpendicular_scaling_factor(9.3, 0.41, PITCH) * 1e3
    c_field = perpendicular_scaling_factor(50.0, 0.8, PITCH) * 1e3
    assert round(float(c_model), 3) == 0.125
    assert round(float(c_field), 3) == 0.344


def test_table_2_4_calculated_scaling_factors():
    rows = thesis_table("table_2_4")
    df = np.array([float(r["frontal_mm"]) for r in rows]) * 1e-3
    dv = np.array([float(r["vertical_mm"]) for r in rows]) * 1e-3
    printed = np.array([float(r["sf_calculated_mm_per_px"]) for r in rows])
    _, sf_v = slant_scaling_factors(df, 0.0, dv, 0.41, 11.27e-3 / 2048)
    np.testing.assert_allclose(sf_v * 1e3, printed, rtol=0, atol=1e-5)


def test_section_3_3_2_pixel_size_at_bridge_ends():
    sf = perpendicular_scaling_factor(np.array([7.30, 11.30]), 0.41, PITCH) * 1e3
    assert list(np.round(sf, 3)) == [0.098, 0.152]


def test_section_3_3_3_ten_millimetres_in_pixels():
    """A 10 mm stage motion was seen as 104.8 px at 7.095 m and 63.5 px at 11.729 m. The
    thesis's pinhole scale f/d reproduces both within 0.3 %; a thin lens focused at 9.3 m
    (v/d) would show 4.6 % more pixels."""
    d = np.array([7.095, 11.729])
    measured = np.array([104.8, 63.5])
    pinhole = 0.010 / perpendicular_scaling_factor(d, 0.41, PITCH)
    thin = 0.010 / perpendicular_scaling_factor(
        d, 0.41, PITCH, focus_distance_m=9.3, model="thin_lens"
    )
    np.testing.assert_allclose(pinhole, measured, rtol=3e-3)
    np.testing.assert_allclose(thin / pinhole, 9.3 / (9.3 - 0.41))
    assert np.all(thin / measured > 1.04)


def _table_3_3_rows():
    for row in thesis_table("table_3_3"):
        yield pytest.param(row, id=f"{row['setup']}-{row['row']}")


@pytest.mark.parametrize("row", list(_table_3_3_rows()))
def test_table_3_3(row):
    f, dfoc = float(row["focal_length_m"]), float(row["focus_distance_m"])
    phi_m = float(row["marker_diameter_m"])
    got = float(apparent_diameter(float(row["distance_m"]), phi_m, f, F_NUMBER, dfoc))
    if row["row"] == "closest":
        assert round(got / PITCH, 1) == float(row["diameter_px"])
        if row["diameter_mm"]:
            assert round(got * 1e3, 3) == float(row["diameter_mm"])
        return
    # Erratum: the "furthest" entries are the diameter at the focus distance (the minimum
    # of Eq. 3.5, where ε = 0), not at the furthest marker.
    at_focus = float(apparent_diameter(dfoc, phi_m, f, F_NUMBER, dfoc))
    assert round(at_focus / PITCH, 1) == float(row["diameter_px"])
    assert round(at_focus * 1e3, 3) == float(row["diameter_mm"])
    correct = {"bridge_model": (71.8, 0.395), "actual_bridge": (72.9, 0.401)}[row["setup"]]
    assert (round(got / PITCH, 1), round(got * 1e3, 3)) == correct
