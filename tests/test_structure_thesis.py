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


def test_vertical_frequency_rises_as_plates_are_removed(vertical_by_plates):
    """Plates are mass only (no stiffness): taking one off lowers M and leaves K, so by
    Courant–Fischer every frequency rises — the order Table 3.4 has. (The calibration is
    fitted to Table 3.4's values, so they are no check of it; the fit's prediction of a
    plate count held out of it is, in tests/test_experiments.py.)"""
    f = [vertical_by_plates[p] for p in (8, 6, 4, 2)]
    assert all(a < b for a, b in pairwise(f))


def test_truss_geometry_and_mass():
    model = warren_truss()
    names = model.node_names
    assert {f"lower_right_{k}" for k in range(9)} <= set(names)
    assert {f"upper_left_{k}" for k in range(1, 8)} <= set(names)
    frame_mass = model.total_mass()
    # Σ ρAL by hand from the docstring's members (4 m, 8 panels of 0.5 m, 0.18 m high,
    # 0.3 m wide, ρ = 2,700 kg/m³): per side a 4 m lower and a 3 m upper chord and two end
    # posts of L 25×25×1.2 (A = (25 + 25 − 1.2)·1.2 mm²); per side seven 0.18 m verticals
    # and six diagonals, and 9 + 7 struts of 0.3 m, of FB 15×2 — 3.659 kg
    diagonal = np.hypot(0.5, 0.18)
    angle_m = 2 * (4.0 + 3.0 + 2 * diagonal)
    flat_m = 2 * (7 * 0.18 + 6 * diagonal) + (9 + 7) * 0.3
    by_hand = 2700.0 * ((50 - 1.2) * 1.2e-6 * angle_m + 15 * 2e-6 * flat_m)
    assert frame_mass == pytest.approx(by_hand, rel=1e-9)
    assert by_hand == pytest.approx(3.659, abs=1e-3)
    full = warren_truss(deck_plates=8)
    assert full.total_mass() - frame_mass == pytest.approx(8 * 2.945)
    assert PLATE_PANELS[2] == (4, 5)


def test_girder_first_bending_frequency_and_truck_deflections():
    from beam_theory import beam_theory_peak_m

    sc = load_scene("field_girder")
    model = build_model(sc)
    basis = scene_modes(sc, model)
    f1 = basis.frequencies_hz[basis.first("vertical")]
    girder = next(m for m in model.members if m.group == "girder")
    ei = 4 * girder.material.youngs_modulus_pa * girder.section.iz_m4  # the four girders
    # Euler–Bernoulli, simply supported: f₁ = π/(2L²)·√(EI/μ), μ the deck's mass per metre
    # (4.03 Hz; the grillage's slab and edge lines add a little stiffness: 4.05 Hz)
    euler = np.pi / (2 * 25.0**2) * np.sqrt(ei / (model.total_mass() / 25.0))
    assert f1 == pytest.approx(euler, rel=0.02)
    span = sc.structure.length_m
    limits = (
        deflection_limit_m(span, "steel, aluminium or concrete", "vehicular"),
        deflection_limit_m(span, "steel, aluminium or concrete", "compound"),
    )
    assert limits == (pytest.approx(0.03125), pytest.approx(0.025))
    for name in ("two_axle_truck", "three_axle_truck", "nine_axle_double_trailer"):
        truck = TABLE_4_2[name]
        peaks = [
            crossing_deflection(
                model,
                basis,
                truck,
                speed_m_s=40 / 3.6,
                lane_x_m=2.3,
                node=model.node(f"girder_{g}_10"),
                span_start_z_m=39.0,
                span_m=span,
            ).peak_deflection_m
            for g in range(4)
        ]
        # the deck shares the truck among the girders: their mean deflection is the
        # quasi-static beam theory of the whole truck on the summed EI (three-axle truck:
        # 2.68 mm), a little more for the dynamics at 40 km/h (measured +1.7 … +4.7 %)
        static = beam_theory_peak_m(truck, span, ei)
        assert np.mean(peaks) / static == pytest.approx(1.02, abs=0.04), name
        assert peaks[1] > np.mean(peaks)  # the girder under the lane carries more
        assert peaks[1] < limits[1]  # span/1000 (thesis max 6.9 mm)
    assert beam_theory_peak_m(TABLE_4_2["three_axle_truck"], span, ei) == pytest.approx(
        2.68e-3, rel=2e-3
    )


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


def test_plate_girder_height_and_sections_are_the_users():
    """The girder's height_m is its steel depth (the web fills it between the flanges):
    1.0 and 1.8 m change the first bending frequency as Euler–Bernoulli says, f ∝ √(EI/μ),
    with EI of the composite section (the steel I and the slab transformed by n = Eₛ/E_c,
    parallel axes about their common centroid) written out here — within 0.5 % (measured
    0.08 and 0.29 %; the model takes the steel's centroid at mid-depth). A web that does
    not fit is refused."""
    from twin.errors import SceneError
    from twin.scene import scene_from_dict
    from twin.structure.sections import CONCRETE, STEEL

    n = STEEL.youngs_modulus_pa / CONCRETE.youngs_modulus_pa

    def composite_iz(h):
        bt, tt, bb, tb, tw, share, ts = 0.40, 0.025, 0.50, 0.032, 0.012, 12.4 / 4, 0.22
        hw = h - tt - tb
        parts = [
            (bb * tb, tb / 2, bb * tb**3 / 12),
            (hw * tw, tb + hw / 2, tw * hw**3 / 12),
            (bt * tt, tb + hw + tt / 2, bt * tt**3 / 12),
            (share / n * ts, h + ts / 2, share / n * ts**3 / 12),
        ]
        area = sum(a for a, _, _ in parts)
        y = sum(a * c for a, c, _ in parts) / area
        return sum(i + a * (c - y) ** 2 for a, c, i in parts)

    sc = load_scene("field_girder")
    assert sc.structure.height_m == 1.357  # the thesis girder: 1,300 mm web + flanges
    found = {}
    for h in (1.0, 1.357, 1.8):
        s = sc.model_copy(update={"structure": sc.structure.model_copy(update={"height_m": h})})
        model = build_model(s)
        basis = scene_modes(s, model)
        found[h] = (basis.frequencies_hz[basis.first("vertical")], model.total_mass())
    f0, m0 = found[1.357]
    for h in (1.0, 1.8):
        f, m = found[h]
        euler = np.sqrt(composite_iz(h) / composite_iz(1.357) * m0 / m)
        assert f / f0 == pytest.approx(euler, rel=0.005), h
    data = sc.model_dump(mode="json")
    data["structure"]["girder_flanges_m"] = [0.3, 0.02, 0.3, 0.02]
    data["structure"]["girder_web_thickness_m"] = 0.01
    thin = build_model(scene_from_dict(data))
    assert thin.total_mass() < build_model(sc).total_mass()
    data["structure"]["height_m"] = 0.03
    with pytest.raises(SceneError, match=r"structure\.height_m: .*leaves no web"):
        scene_from_dict(data)
