"""What the FE model cannot solve is refused where the user first asks (``twin scene
check``) with the node, the DOF and the fix that fits; tiny models solve; a tower's modes
are named in its own axes — each against a closed form (issue 30)."""

from __future__ import annotations

import numpy as np
import pytest
import tomli_w
from scipy.optimize import brentq
from test_custom_structure import _girder

from twin.scene.io import scene_from_dict
from twin.structure.build import build_model, scene_modes

E_PA, G_PA, RHO = 2.1e11, 8.1e10, 7850.0


def _panel_truss(*, mass_kg: float = 50.0, braced: bool = True, held_ux: bool = False) -> dict:
    """A planar bar truss in the y–z plane: two chords of 4 nodes, posts, and (braced) one
    diagonal per panel; pinned and roller ends."""
    d = _girder()
    st = d["structure"]
    nodes = []
    for i in range(4):
        for chord, y in (("b", 0.0), ("t", 2.0)):
            nodes.append({"name": f"{chord}{i}", "xyz_m": [0.0, y, 5.0 + 2.0 * i]})
    nodes[0]["support"], nodes[6]["support"] = "pinned", "roller"
    nodes[2]["mass_kg"] = mass_kg
    if held_ux:
        for n in nodes:
            n["restrain"] = ["ux"]
    pairs = [(f"{c}{i}", f"{c}{i + 1}") for i in range(3) for c in "bt"]
    pairs += [(f"b{i}", f"t{i}") for i in range(4)]
    pairs += [(f"b{i}", f"t{i + 1}") for i in range(3)] if braced else []
    st["nodes"] = nodes
    st["members"] = [
        {"n1": a, "n2": b, "section": "box", "material": "weathering", "kind": "bar"}
        for a, b in pairs
    ]
    st["modes"] = 6
    d["markers"] = [dict(m, node="b1", attach_m=[0.0, 0.0, 7.0]) for m in d["markers"][1:3]]
    return d


def _check(cli, tmp_path, data: dict, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return cli("scene", "check", str(path))


def test_mass_on_a_dof_nothing_stiffens_is_refused_at_scene_check(cli, tmp_path):
    """A planar bar truss with a point mass: its nodes have mass along ux and no stiffness
    (was: the DOFs dropped silently, modes returned, exit 0)."""
    for command in (("scene", "check"), ("modes",)):
        path = tmp_path / "planar.toml"
        path.write_text(tomli_w.dumps(_panel_truss()))
        res = cli(*command, str(path))
        assert res.code == 2 and res.err.count("\n") == 1, res.err
        assert "carry mass but nothing stiffens them, first node 't0' ux" in res.err
        assert "restrain ux at each such node" in res.err and "spring" in res.err
    assert _check(cli, tmp_path, _panel_truss(held_ux=True)).code == 0  # the fix works


def test_an_unbraced_panel_is_a_mechanism_told_to_brace(cli, tmp_path):
    """Posts and chords without diagonals shear freely: not "restrain uz at a support"
    (the supports hold the structure; the panels are the mechanism)."""
    res = _check(cli, tmp_path, _panel_truss(mass_kg=0.0, braced=False, held_ux=True))
    assert res.code == 2, res.err
    assert "a mechanism" in res.err and "add a brace" in res.err
    assert "restrain" not in res.err
    # the whole structure free to move is the other case: there the advice is a restraint
    free = _girder(restrain=())  # torsion held nowhere: the girder spins about its axis
    res = _check(cli, tmp_path, free, "free.toml")
    assert res.code == 2 and "the whole structure moving" in res.err, res.err
    assert "restrain rz at a support" in res.err


def test_a_model_with_one_free_dof_solves():
    """One bar, fixed at one end, the other free only along the bar, carrying 10 t: one
    axial mode, against the exact continuum root β tan β = ρAL/M (was: "no free degrees
    of freedom" — the solver asked for len(free) − 1 modes)."""
    d = _panel_truss()
    st = d["structure"]
    st["nodes"] = [
        {"name": "a", "xyz_m": [0.0, 0.0, 5.0], "support": "fixed"},
        {"name": "b", "xyz_m": [0.0, 0.0, 7.0], "mass_kg": 1e4,
         "restrain": ["ux", "uy", "rx", "ry", "rz"]},
    ]  # fmt: skip
    st["members"] = [{"n1": "a", "n2": "b", "section": "box", "material": "weathering",
                      "kind": "bar"}]  # fmt: skip
    for m in d["markers"]:
        m.update(node="b", attach_m=[0.0, 0.0, 7.0])
    sc = scene_from_dict(d)
    basis = scene_modes(sc, build_model(sc))
    from test_custom_structure import AREA
    from test_custom_structure import E_PA as E
    from test_custom_structure import RHO as R

    length = 2.0
    ratio = R * AREA * length / 1e4
    beta = brentq(lambda b: b * np.tan(b) - ratio, 1e-6, 1.0)
    exact = beta / (2 * np.pi * length) * np.sqrt(E / R)
    assert len(basis.frequencies_hz) == 1 and basis.kinds == ("axial",)
    assert basis.frequencies_hz[0] == pytest.approx(exact, rel=2e-3)


def test_a_marker_far_from_its_node_is_refused(cli, tmp_path):
    d = _panel_truss(held_ux=True)
    d["markers"][0]["attach_m"] = [0.0, 0.0, 16.0]  # 9 m along the span from node b1
    res = _check(cli, tmp_path, d)
    assert res.code == 2 and "markers[0].attach_m: 9.00 m from its node 'b1', 5.00 m" in res.err
    d["markers"][0].pop("node")  # the nearest node, but 5 m beyond the structure's end
    res = _check(cli, tmp_path, d)
    assert res.code == 2 and "beyond the structure's end" in res.err


def _pylon() -> tuple[dict, float, float, float, float]:
    """A 10 m steel column, fixed at its foot, along world y (a pylon): a generic section
    with two bending stiffnesses and a torsion constant chosen so that its first three modes
    are bending about each axis and twist."""
    d = _girder()
    st = d["structure"]
    length, area, i1, i2, j = 10.0, 0.01, 2e-4, 8e-5, 1.6e-6
    st["materials"] = [{"name": "steel_s", "youngs_modulus_pa": E_PA, "shear_modulus_pa": G_PA,
                        "density_kg_m3": RHO}]  # fmt: skip
    props = {"area_m2": area, "iy_m4": i1, "iz_m4": i2, "j_m4": j}
    st["sections"] = [{"name": "col", "shape": "generic", "dims_m": props}]
    st["nodes"] = [
        {"name": "foot", "xyz_m": [0.0, 0.0, 20.0], "support": "fixed"},
        {"name": "top", "xyz_m": [0.0, length, 20.0]},
    ]
    st["members"] = [{"n1": "foot", "n2": "top", "section": "col", "material": "steel_s",
                      "segments": 40}]  # fmt: skip
    st["modes"] = 4
    for m in d["markers"]:
        m.update(node="top", attach_m=[0.0, length, 20.0])
    return d, length, area, (i1, i2), j


def test_a_pylon_is_named_in_its_own_axes():
    """Cantilever bending f = 1.8751² / (2π L²) √(EI / ρA) about each axis and St Venant
    twist f = √(GJ / ρ(I₁+I₂)) / (4L): kinds "bending about x/z" and "torsional" (were:
    its along-bridge bending "axial", its twist "lateral")."""
    d, length, area, inertias, j = _pylon()
    sc = scene_from_dict(d)
    basis = scene_modes(sc, build_model(sc))
    f, kinds = basis.frequencies_hz[:3], basis.kinds[:3]
    bend = sorted(1.875104**2 / (2 * np.pi * length**2) * np.sqrt(E_PA * i / (RHO * area))
                  for i in inertias)  # fmt: skip
    twist = np.sqrt(G_PA * j / (RHO * sum(inertias))) / (4 * length)
    np.testing.assert_allclose(f, [*bend, twist], rtol=2e-3)
    assert set(kinds[:2]) == {"bending about x", "bending about z"} and kinds[2] == "torsional"
