"""Model updating (``twin calibrate``): stiffness factors recovered from modes of a
perturbed truss, the insensitive ones reported as unidentifiable, the CLI's files and
errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.analysis.updating import (
    MeasuredMode,
    Parameter,
    calibrate,
    fe_modes,
    parse_parameter,
    with_values,
)
from twin.errors import TwinError
from twin.scene import load_scene

TRUTH = {"lower chord": 0.8, "diagonal": 1.15, "upper strut": 0.9}


def _measured(scene, n=9, noise=0.001, seed=0):
    """Modes of the perturbed truss at the markers, frequencies scattered by 0.1 %."""
    rng = np.random.default_rng(seed)
    params = [Parameter(f"stiffness:{g}", 0.5, 1.5) for g in TRUTH]
    f, s = fe_modes(with_values(scene, params, np.array(list(TRUTH.values()))), n)
    out = []
    for k in range(n):
        shape = {
            str(m.id): {"lateral": float(s[i, 0, k]), "vertical": float(s[i, 1, k])}
            for i, m in enumerate(scene.markers)
            if not m.fiducial
        }
        out.append(MeasuredMode(float(f[k]) * (1 + noise * rng.standard_normal()), None, shape))
    return out


def test_all_stiffness_scaled_scales_every_frequency_by_its_root():
    sc = load_scene("dual_side_truss")
    groups = [
        "lower chord",
        "upper chord",
        "end post",
        "vertical",
        "diagonal",
        "lower strut",
        "upper strut",
        "lateral bracing",
    ]
    params = [Parameter(f"stiffness:{g}", 0.1, 2.0) for g in groups]
    f1, _ = fe_modes(sc, 6)
    f2, _ = fe_modes(with_values(sc, params, np.full(len(groups), 0.81)), 6)
    np.testing.assert_allclose(f2, 0.9 * f1, rtol=1e-9)  # ω ∝ √k, mass unchanged


def test_three_perturbed_groups_are_recovered_and_an_insensitive_one_is_not_guessed():
    sc = load_scene("dual_side_truss")
    params = [Parameter(f"stiffness:{g}", 0.5, 1.5) for g in TRUTH]
    params.append(Parameter("stiffness:vertical", 0.5, 1.5))
    cal = calibrate(sc, _measured(sc), params)
    for p, v, ok in zip(cal.params[:3], cal.values[:3], cal.identifiable[:3], strict=True):
        assert ok and v == pytest.approx(TRUTH[p.group], rel=0.03), (p.name, v)
    assert not cal.identifiable[3] and cal.values[3] == 1.0  # reported, left at its start
    assert np.nanmax(np.abs(cal.after_hz / [m.frequency_hz for m in cal.measured] - 1)) < 0.005
    assert cal.scene.structure.stiffness_factors["lower chord"] == pytest.approx(0.8, rel=0.03)


def test_parameters_are_checked():
    assert parse_parameter("stiffness:lower chord=0.5:1.5") == Parameter(
        "stiffness:lower chord", 0.5, 1.5
    )
    with pytest.raises(TwinError, match="is not NAME=LOW:HIGH"):
        parse_parameter("added_mass_kg")
    with pytest.raises(TwinError, match="lower bound 2 is not below 1"):
        parse_parameter("added_mass_kg=2:1")
    sc = load_scene("dual_side_truss")
    with pytest.raises(TwinError, match="not a numeric field of \\[structure\\]"):
        calibrate(sc, _measured(sc, n=2), [Parameter("kind", 0, 1)])
    with pytest.raises(TwinError, match="no member group 'deck'"):
        calibrate(sc, _measured(sc, n=2), [Parameter("stiffness:deck", 0.5, 1.5)])


def test_calibrate_command_writes_the_updated_scene(cli, tmp_path):
    sc = load_scene("dual_side_truss")
    # modes of the truss with only its lower chords 20 % softer: the fit must find 0.8
    truth = [Parameter("stiffness:lower chord", 0.5, 1.5)]
    f, s = fe_modes(with_values(sc, truth, np.array([0.8])), 6)
    moving = [(i, m) for i, m in enumerate(sc.markers) if not m.fiducial]
    modes = [
        {
            "frequency_hz": float(f[k]),
            "shape": {
                str(m.id): {"lateral": float(s[i, 0, k]), "vertical": float(s[i, 1, k])}
                for i, m in moving
            },
            "credible": True,
        }
        for k in range(6)
    ]
    (tmp_path / "modes.json").write_text(json.dumps({"modes": modes}))
    out = tmp_path / "updated.toml"
    args = ["calibrate", "dual_side_truss", "--modes", str(tmp_path / "modes.json")]
    res = cli(*args, "--param", "stiffness:lower chord=0.5:1.5", "--out", str(out), "--json")
    assert res.code == 0, res.err
    report = json.loads(res.out)
    assert report["parameters"][0]["identifiable"] and len(report["modes"]) == 6
    assert report["parameters"][0]["value"] == pytest.approx(0.8, rel=1e-3)
    assert load_scene(out).structure.stiffness_factors["lower chord"] == pytest.approx(
        report["parameters"][0]["value"]
    )
    png = out.with_suffix(".png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert cli(*args).code == 2  # no --param
    bad = cli("calibrate", "dual_side_truss", "--param", "added_mass_kg=0:1")
    assert bad.code == 2 and "--modes / --tracks: give exactly one" in bad.err


def test_a_stiffness_loss_is_seen_or_not_by_the_layout(cli):
    """10 % off the diagonals moves the second mode by −0.69 % (beyond 3 × 0.1 %); 10 %
    off the verticals moves no mode by more than 0.05 % — the same verticals calibration
    calls unidentifiable. Checked against Rayleigh's quotient of the undamaged mode with
    the damaged stiffness, λ' ≤ φᵀK'φ = λ(1 − 0.1·e_g), e_g the diagonals' share of the
    mode's strain energy: an upper bound that the re-solved eigenproblem must meet, and
    first-order accurate (here −0.63 % against −0.69 %)."""
    from twin.analysis.damage import damage_changes
    from twin.structure.build import build_model
    from twin.structure.modes import modal_analysis

    sc = load_scene("dual_side_truss")
    diag = damage_changes(sc, "diagonal", 0.9, 4)
    model, halved = build_model(sc), build_model(sc)
    halved.scale_stiffness({"diagonal": 0.5})
    k_full, k_half = model.assemble()[0], halved.assemble()[0]
    basis = modal_analysis(model, 4)
    for j, change in enumerate(diag):
        phi = basis.shapes[:, j]
        share = phi @ (2 * (k_full - k_half) @ phi) / (2 * np.pi * basis.frequencies_hz[j]) ** 2
        bound = np.sqrt(1 - 0.1 * share) - 1
        assert change.change <= bound + 1e-9
        assert change.change == pytest.approx(bound, rel=0.15)
    assert diag[1].visible and diag[1].change < -3 * 0.001
    assert all(c.damaged_hz < c.frequency_hz for c in diag)  # softer: every mode lower
    vert = damage_changes(sc, "vertical", 0.9, 8)
    assert max(abs(c.change) for c in vert) < 0.001 and not any(c.visible for c in vert)
    res = cli("plan", "dual_side_truss", "--damage", "diagonal=0.9", "--json")
    assert res.code == 0 and json.loads(res.out)["damage"][1]["visible"]
    bad = cli("plan", "dual_side_truss", "--damage", "deck=0.9")
    assert bad.code == 2 and "no member group 'deck'" in bad.err


def test_a_parameter_held_at_its_bound_is_not_reported_as_fitted():
    """The lower chords are × 0.8; bounds 0.9–1.5 stop the fit at 0.9: reported as held at
    the bound (the solver's own Jacobian is zero there, which read as "not moved")."""
    sc = load_scene("dual_side_truss")
    cal = calibrate(sc, _measured(sc, n=6), [Parameter("stiffness:lower chord", 0.9, 1.5)])
    assert cal.at_bound[0] == -1 and not cal.identifiable[0]
    assert np.isfinite(cal.std[0]) and cal.values[0] == 1.0  # left at the scene's value


def test_several_cases_share_parameters_and_modes_without_shapes_pair_by_kind():
    """Table 3.4's situation: the truss with 8 and with 2 deck plates, only the first
    vertical and lateral frequency of each (no shapes). The added mass and the joint
    factor that made them are recovered from a wrong start."""
    from twin.analysis.updating import calibrate_cases, fe_modes_with_kinds

    truth = {"added_mass_kg": 6.0, "joint_axial_factor": 0.7}
    params = [Parameter("added_mass_kg", 0.0, 20.0), Parameter("joint_axial_factor", 0.2, 1.0)]
    base = load_scene("dual_side_truss")
    cases = []
    for plates in (8, 2):
        st = base.structure.model_copy(update={"deck_plates": plates, **truth})
        f, _, kinds = fe_modes_with_kinds(base.model_copy(update={"structure": st}), 12)
        measured = [
            MeasuredMode(float(f[kinds.index(k)]), direction=k) for k in ("vertical", "lateral")
        ]
        start = base.structure.model_copy(
            update={"deck_plates": plates, "added_mass_kg": 9.0, "joint_axial_factor": 0.5}
        )
        cases.append((base.model_copy(update={"structure": start}), measured))
    cal = calibrate_cases(cases, params)
    assert cal.identifiable.all()
    np.testing.assert_allclose(cal.values, list(truth.values()), rtol=0.01)
    assert len(cal.scenes) == 2 and cal.scenes[1].structure.deck_plates == 2
    np.testing.assert_allclose(cal.after_hz, [m.frequency_hz for m in cal.measured], rtol=1e-4)
