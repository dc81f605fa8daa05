"""The thesis structures: calibrated truss (Table 3.4), field girder under Table 4.2 trucks."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from twin.data import table_3_4
from twin.data.vehicles import TABLE_4_2
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes
from twin.structure.deflection import crossing_deflection, deflection_limit_m
from twin.structure.generators import PLATE_PANELS, warren_truss

TABLE_3_4_VERTICAL = {p: v for p, (v, _) in table_3_4().items()}


def truss_scene(plates: int):
    sc = load_scene("dual_side_truss")
    st = sc.structure.model_copy(update={"deck_plates": plates})
    return sc.model_copy(update={"structure": st})


@pytest.fixture(scope="module")
def vertical_by_plates():
    out = {}
    for plates in TABLE_3_4_VERTICAL:
        basis = scene_modes(truss_scene(plates), n_modes=20)
        out[plates] = float(basis.frequencies_hz[basis.first("vertical")])
    return out


def test_truss_vertical_frequencies_follow_table_3_4(vertical_by_plates):
    for plates, thesis in TABLE_3_4_VERTICAL.items():
        assert vertical_by_plates[plates] == pytest.approx(thesis, rel=0.02)


def test_vertical_frequency_rises_as_plates_are_removed(vertical_by_plates):
    f = [vertical_by_plates[p] for p in (8, 6, 4, 2)]
    assert all(a < b for a, b in pairwise(f))


def test_truss_geometry_and_mass():
    model = warren_truss()
    names = model.node_names
    assert {f"lower_right_{k}" for k in range(9)} <= set(names)
    assert {f"upper_left_{k}" for k in range(1, 8)} <= set(names)
    frame_mass = model.total_mass()
    assert 3.0 < frame_mass < 4.5  # aluminium angles and flat bars of a 4 m truss
    full = warren_truss(deck_plates=8)
    assert full.total_mass() - frame_mass == pytest.approx(8 * 2.945)
    assert PLATE_PANELS[2] == (4, 5)


def test_girder_first_bending_frequency_and_truck_deflections():
    sc = load_scene("field_girder")
    model = build_model(sc)
    basis = scene_modes(sc, model)
    f1 = basis.frequencies_hz[basis.first("vertical")]
    assert 3.0 < f1 < 5.0  # a 25 m composite plate girder: f ≈ 80/L … 120/L Hz
    span = sc.structure.length_m
    mid = model.node("girder_1_10")  # girder under the near lane, mid-span
    limits = (
        deflection_limit_m(span, "steel, aluminium or concrete", "vehicular"),
        deflection_limit_m(span, "steel, aluminium or concrete", "compound"),
    )
    assert limits == (pytest.approx(0.03125), pytest.approx(0.025))
    peaks = {}
    for name in ("two_axle_truck", "three_axle_truck", "nine_axle_double_trailer"):
        res = crossing_deflection(
            model,
            basis,
            TABLE_4_2[name],
            speed_m_s=40 / 3.6,
            lane_x_m=2.3,
            node=mid,
            span_start_z_m=39.0,
            span_m=span,
        )
        peaks[name] = res.peak_deflection_m
    # heavier trucks deflect more; all stay well inside span/1000 (thesis max 6.9 mm)
    assert peaks["two_axle_truck"] < peaks["three_axle_truck"] < peaks["nine_axle_double_trailer"]
    assert 1e-3 < peaks["three_axle_truck"] < limits[1]


def test_static_check_of_girder_stiffness():
    """Mid-span deflection of the grillage under a central point load against beam theory
    for the summed girder stiffness (the slab spreads the load over all girders)."""
    from twin.structure.response import static_displacement

    model = build_model(load_scene("field_girder"))
    f = np.zeros(model.n_dof)
    p = 100e3
    for g in range(4):
        f[6 * model.node(f"girder_{g}_10") + 1] = -p / 4
    u = static_displacement(model, f)
    girder = next(m for m in model.members if m.group == "girder")
    ei = 4 * girder.material.youngs_modulus_pa * girder.section.iz_m4
    w = -np.mean([u[6 * model.node(f"girder_{g}_10") + 1] for g in range(4)])
    assert w == pytest.approx(p * 25.0**3 / (48 * ei), rel=0.03)
