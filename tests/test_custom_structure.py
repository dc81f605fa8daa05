"""A bridge written in the scene format without workarounds: a three-span continuous
girder with a user material, a line mass and torsion held at the supports, against the
exact (Euler–Bernoulli, St Venant) solutions; and refusal of a structure left free to
move."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from scipy.optimize import brentq

from twin.errors import TwinError
from twin.scene import load_scene
from twin.scene.io import scene_from_dict
from twin.structure.build import build_model, scene_modes

SPAN_M, SEGMENTS = 10.0, 40
E_PA, NU, RHO = 1.9e11, 0.29, 7700.0
AREA, IZ, IY, J = 0.01, 2e-4, 8e-4, 5e-5  # iz: vertical bending, iy: lateral
ADDED_KG_PER_M = 150.0


def _girder(restrain=("rz",)) -> dict:
    base = load_scene("cc_truss").model_dump(mode="json", exclude_none=True)
    names = [f"s{i}" for i in range(4)]
    base["structure"] = {
        "kind": "custom",
        "materials": [
            {
                "name": "weathering",
                "youngs_modulus_pa": E_PA,
                "poissons_ratio": NU,
                "density_kg_m3": RHO,
            }
        ],
        "nodes": [
            {
                "name": n,
                "xyz_m": [0.0, 0.3, 5.0 + SPAN_M * i],
                "support": "pinned",
                "restrain": list(restrain),
            }
            for i, n in enumerate(names)
        ],
        "sections": [
            {
                "name": "box",
                "shape": "generic",
                "dims_m": {"area_m2": AREA, "iy_m4": IY, "iz_m4": IZ, "j_m4": J},
            }
        ],
        "members": [
            {
                "n1": a,
                "n2": b,
                "section": "box",
                "material": "weathering",
                "segments": SEGMENTS,
                "added_mass_kg_per_m": ADDED_KG_PER_M,
            }
            for a, b in itertools.pairwise(names)
        ],
        "modes": 12,
    }
    base.pop("load")
    base.pop("contact_sensors", None)
    for m in base["markers"]:
        m.pop("node", None)
    base["markers"][1]["node"] = "s0-s1/20"  # a generated node, by name: mid first span
    base["markers"][1]["attach_m"][2] = 5.0 + SPAN_M / 2  # hung at it
    return base


def _three_span_roots(n: int) -> list[float]:
    """λL of a continuous beam of three equal pinned spans: the 12×12 determinant of the
    exact Euler–Bernoulli span solutions (w = A sin λx + B cos λx + C sinh λx + D cosh λx)
    with zero deflection at the supports, zero moment at the ends and slope and moment
    continuous over the piers."""

    def rows(lx: float):
        s, c, sh, ch = np.sin(lx), np.cos(lx), np.sinh(lx), np.cosh(lx)
        return np.array([s, c, sh, ch]), np.array([c, -s, ch, sh]), np.array([-s, -c, sh, ch])

    def det(lam_l: float) -> float:
        a = np.zeros((12, 12))
        (w0, d0, m0), (wl, dl, ml) = rows(0.0), rows(lam_l)
        eqs = [[(0, w0)], [(0, m0)]]
        for j in range(2):
            eqs += [[(j, wl)], [(j + 1, w0)], [(j, dl), (j + 1, -d0)], [(j, ml), (j + 1, -m0)]]
        eqs += [[(2, wl)], [(2, ml)]]
        for r, terms in enumerate(eqs):
            for j, vec in terms:
                a[r, 4 * j : 4 * j + 4] += vec
        return np.linalg.det(a * np.tile([1, 1, 1 / np.cosh(lam_l), 1 / np.cosh(lam_l)], 3))

    xs = np.linspace(2.0, 10.0, 2001)
    v = [det(x) for x in xs]
    roots = [brentq(det, xs[i], xs[i + 1]) for i in range(2000) if v[i] * v[i + 1] < 0]
    return roots[:n]


def test_three_span_girder_matches_the_exact_solutions():
    sc = scene_from_dict(_girder())
    model = build_model(sc)
    basis = scene_modes(sc, model)
    m = RHO * AREA + ADDED_KG_PER_M
    assert model.total_mass() == pytest.approx(m * 3 * SPAN_M, rel=1e-12)
    lam = np.array(_three_span_roots(3))
    assert lam[:3] == pytest.approx([np.pi, 3.5564, 4.2975], abs=1e-4)  # the textbook values
    bend = lambda ei: lam**2 / (2 * np.pi * SPAN_M**2) * np.sqrt(ei / m)  # noqa: E731
    g = E_PA / (2 * (1 + NU))
    torsion = 1 / (2 * SPAN_M) * np.sqrt(g * J / (m * (IY + IZ) / AREA))  # spans held at piers
    f, kinds = basis.frequencies_hz, basis.kinds
    vertical = f[[k == "vertical" for k in kinds]][:3]
    lateral = f[[k == "lateral" for k in kinds]][:3]
    twist = f[[k == "torsional" for k in kinds]][:3]
    np.testing.assert_allclose(vertical, bend(E_PA * IZ), rtol=1e-3)
    np.testing.assert_allclose(lateral, bend(E_PA * IY), rtol=1e-3)
    np.testing.assert_allclose(twist, torsion, rtol=1e-3)  # three spans, one frequency
    assert f[0] > 1.0  # no rigid-body mode
    assert set(kinds[:9]) <= {"vertical", "lateral", "torsional"}
    # the marker on the generated node follows that node
    assert sc.markers[1].node == "s0-s1/20" and "s0-s1/20" in model.node_names


def test_a_girder_free_to_twist_is_refused_in_one_line(cli, tmp_path):
    import tomli_w

    sc = scene_from_dict(_girder(restrain=()))
    with pytest.raises(
        TwinError, match=r"zero-frequency mode.*mostly rz.*whole structure moving.*restrain rz"
    ):
        scene_modes(sc, build_model(sc))
    path = tmp_path / "free.toml"
    path.write_text(tomli_w.dumps(_girder(restrain=())))
    res = cli("modes", str(path))
    assert res.code == 2 and res.err.count("\n") == 1 and "restrain rz" in res.err


def test_springs_lumped_mass_and_bad_tables(tmp_path):
    """A torsion spring instead of the restraint; lumped masses; a material with both G
    and ν, an unknown material and a duplicate generated name are one-line errors."""
    d = _girder(restrain=())
    for n in d["structure"]["nodes"]:
        n["springs"] = {"rz": 1e12}  # stiff: as good as held
    d["structure"]["mass_model"] = "lumped"
    basis = scene_modes(sc := scene_from_dict(d), build_model(sc))
    held = scene_modes(s2 := scene_from_dict(_girder()), build_model(s2))
    assert basis.frequencies_hz[0] == pytest.approx(held.frequencies_hz[0], rel=2e-3)
    bad = _girder()
    bad["structure"]["materials"][0]["shear_modulus_pa"] = 7e10
    with pytest.raises(TwinError, match="give exactly one of shear_modulus_pa, poissons_ratio"):
        scene_from_dict(bad)
    bad = _girder()
    bad["structure"]["nodes"][1]["name"] = "s0"
    with pytest.raises(TwinError, match=r"nodes\[1\]\.name: duplicate node name 's0'"):
        scene_from_dict(bad)
    bad = _girder()
    bad["structure"]["sections"][0]["dims_m"] = {"area_m2": 0.01}
    with pytest.raises(TwinError, match=r"generic section needs .* \(missing iy_m4, iz_m4, j_m4\)"):
        build_model(scene_from_dict(bad))
    bad = _girder()
    bad["structure"]["nodes"].append({"name": "s0-s1/3", "xyz_m": [5.0, 5.0, 5.0]})
    with pytest.raises(TwinError, match="node name 's0-s1/3' is taken"):
        build_model(scene_from_dict(bad))
    bad = _girder()
    bad["structure"]["members"][0]["material"] = "titanium"
    with pytest.raises(TwinError, match=r"members\[0\]\.material: 'titanium' is neither"):
        scene_from_dict(bad)


def test_structure_nodes_lists_what_can_be_attached(cli, tmp_path):
    import tomli_w

    path = tmp_path / "girder.toml"
    path.write_text(tomli_w.dumps(_girder()))
    res = cli("structure", "nodes", str(path), "--json")
    assert res.code == 0, res.err
    rows = {r["name"]: r for r in json.loads(res.out)}
    assert len(rows) == 4 + 3 * (SEGMENTS - 1)
    assert rows["s0"]["held"] == ["ux", "uy", "uz", "rz"]
    assert rows["s0-s1/20"]["z_m"] == pytest.approx(5.0 + SPAN_M / 2)
    assert rows["s0-s1/20"]["used_by"] == ["marker 1"]
    res = cli("structure", "nodes", "cc_truss")
    assert res.code == 0 and "lower_right_4" in res.out


def test_a_one_element_span_is_classified_by_its_end_rotations():
    """A single element per span: no node translates in its bending modes (only the end
    rotations move, and the roller lets a trace of axial sliding in) — the modes are
    lateral (weak axis, 2.57 Hz) and vertical (5.14 Hz), not "axial"."""
    from twin.structure import sections as S
    from twin.structure.model import FEModel
    from twin.structure.modes import modal_analysis

    m = FEModel()
    a, b = m.add_node((0, 0, 0), "a"), m.add_node((0, 0, 10), "b")
    m.add_member(a, b, S.rectangle(0.1, 0.2), S.STEEL)
    m.support(a, (True, True, True, False, False, True))
    m.support(b, (True, True, False, False, False, False))
    basis = modal_analysis(m, 3)
    assert basis.kinds[:2] == ("lateral", "vertical")
    assert basis.frequencies_hz[1] == pytest.approx(2 * basis.frequencies_hz[0], rel=1e-6)


def test_added_rotary_inertia_sets_the_torsion_frequency():
    """A deck's rotary inertia given on the members (μ b²/12 for 150 kg/m over 2 m): the
    spans' torsion frequency is √(GJ / (ρ(I_y + I_z) + that)) / 2L."""
    d = _girder()
    extra = ADDED_KG_PER_M * 2.0**2 / 12
    for mb in d["structure"]["members"]:
        mb["added_rotary_inertia_kg_m"] = extra
    sc = scene_from_dict(d)
    basis = scene_modes(sc, build_model(sc))
    g = E_PA / (2 * (1 + NU))
    expected = np.sqrt(g * J / (RHO * (IY + IZ) + extra)) / (2 * SPAN_M)
    twist = basis.frequencies_hz[[k == "torsional" for k in basis.kinds]]
    assert twist[0] == pytest.approx(expected, rel=1e-3)
