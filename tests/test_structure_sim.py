"""Ground truth from a scene: marker kinematics, load cases, the CLI and custom structures."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.scene import load_scene, scene_from_dict
from twin.scene.models import Marker
from twin.structure.build import build_model, scene_modes
from twin.structure.kinematics import marker_shapes, skew
from twin.structure.model import FEModel
from twin.structure.response import modal_response, modal_response_loop
from twin.structure.sections import STEEL, rectangle
from twin.structure.simulate import simulate


def test_rigid_jig_offset_adds_rotation_cross_offset():
    model = FEModel()
    model.add_node((0.0, 0.0, 0.0), "a")
    shapes = np.zeros((6, 2))
    shapes[1, 0] = 1.0  # mode 0: node moves up
    shapes[5, 1] = 0.1  # mode 1: node rotates about z (bridge axis)
    mk = Marker(
        id=0, diameter_m=0.008, attach_m=(0, 0, 0), jig_offset_m=(-0.035, 0, 0.08), node="a"
    )
    s = marker_shapes(model, shapes, (mk,))[0]
    np.testing.assert_allclose(s[:, 0], [0, 1, 0])
    np.testing.assert_allclose(s[:, 1], np.cross([0, 0, 0.1], [-0.035, 0, 0.08]))
    np.testing.assert_allclose(
        skew(np.array([1.0, 2, 3])) @ [4, 5, 6], np.cross([1, 2, 3], [4, 5, 6])
    )
    fid = mk.model_copy(update={"fiducial": True})
    assert not marker_shapes(model, shapes, (fid,)).any()


def test_tap_response_of_the_dual_side_truss():
    sc = load_scene("dual_side_truss")
    # a vertical tap on both chords (the shipped scene taps obliquely, to excite the
    # lateral modes too)
    vertical = sc.load.model_copy(update={"tap_direction": (0.0, -1.0, 0.0)})
    sc = sc.model_copy(update={"load": vertical})
    gt, model, basis = simulate(sc)
    assert gt.marker_displacement_m.shape == (2400, 18, 3)
    assert np.all(gt.marker_displacement_m[: int(0.5 * 240)] == 0)  # at rest before the tap
    fid = [i for i, m in enumerate(sc.markers) if m.fiducial]
    assert fid == [0, 8, 9, 17] and not gt.marker_displacement_m[:, fid].any()
    vert = gt.marker_displacement_m[:, :, 1]
    # symmetric tap: both sides move alike; the mid-span markers 4/13 move most
    np.testing.assert_allclose(vert[:, 1:8], vert[:, 10:17], atol=1e-3 * np.abs(vert).max())
    assert int(np.argmax(np.abs(vert[:, :9]).max(axis=0))) == 4
    # the record decays and its dominant frequency is the first vertical mode
    spec = np.abs(np.fft.rfft(vert[240:, 4]))
    f_peak = np.fft.rfftfreq(len(vert) - 240, 1 / 240)[np.argmax(spec)]
    assert f_peak == pytest.approx(basis.frequencies_hz[basis.first("vertical")], abs=0.3)
    assert gt.node_displacement_m.shape == (2400, len(model.nodes), 3)


def test_mode_shapes_have_a_sign_convention():
    from twin.structure.modes import fix_signs

    sc = load_scene("dual_side_truss")
    _, _, basis = simulate(
        sc.model_copy(update={"load": sc.load.model_copy(update={"duration_s": 0.1})})
    )
    shapes = basis.shapes
    for k in range(shapes.shape[1]):
        mag = np.abs(shapes[:, k])
        first = int(np.argmax(mag >= (1 - 1e-6) * mag.max()))
        assert shapes[first, k] > 0
    flipped = fix_signs(-shapes)
    np.testing.assert_array_equal(flipped, shapes)


def test_exact_scheme_equals_plain_loop_and_has_no_drift():
    omega, zeta = np.array([2 * np.pi * 4.0]), np.array([0.0])
    dt, steps = 1 / 60, 126_000
    p = np.zeros((steps, 1))
    p[:60, 0] = omega[0] ** 2 * 1e-3  # 1 mm static push for one second, then free
    q, _ = modal_response(omega, zeta, p, dt)
    np.testing.assert_allclose(q[:2000], modal_response_loop(omega, zeta, p[:2000], dt), atol=1e-15)
    amp_start = np.abs(q[100:400]).max()
    amp_end = np.abs(q[-300:]).max()
    assert amp_end == pytest.approx(amp_start, rel=1e-6)  # undamped: no amplitude drift


def test_traffic_load_twists_the_deck():
    sc = load_scene("field_girder")
    gt, model, _ = simulate(sc)
    assert gt.times_s[-1] == pytest.approx(12.0 - 1 / 60)
    mid = model.node("girder_1_10")
    far = model.node("girder_3_10")
    w = gt.node_displacement_m[:, :, 1]
    # the truck in the near lane deflects the near girder more than the far one
    assert w[:, mid].min() < 1.5 * w[:, far].min() < 0


def test_custom_structure_from_tables(cli, tmp_path):
    base = load_scene("cc_truss").model_dump(mode="json", exclude_none=True)
    base["structure"] = {
        "kind": "custom",
        "length_m": 4.0,
        "width_m": 0.1,
        "height_m": 0.1,
        "nodes": [
            {"name": "a", "xyz_m": [0.0, 0.3, 7.1], "support": "fixed"},
            {"name": "b", "xyz_m": [0.0, 0.3, 11.1]},
        ],
        "sections": [
            {"name": "bar", "shape": "rectangle", "dims_m": {"width_m": 0.05, "height_m": 0.05}}
        ],
        "members": [{"n1": "a", "n2": "b", "section": "bar", "material": "steel", "segments": 20}],
    }
    base.pop("load")
    base.pop("contact_sensors", None)  # they name truss nodes, which this beam lacks
    for m in base["markers"]:
        m.pop("node", None)  # each marker then hangs on the beam node nearest it
    sc = scene_from_dict(base)
    basis = scene_modes(sc, build_model(sc), n_modes=4)
    sec = rectangle(0.05, 0.05)
    ei, mu = STEEL.youngs_modulus_pa * sec.iz_m4, STEEL.density_kg_m3 * sec.area_m2
    cantilever = 1.875104069**2 / (2 * np.pi * 16.0) * np.sqrt(ei / mu)
    assert basis.frequencies_hz[0] == pytest.approx(cantilever, rel=5e-3)
    bad = dict(base)
    bad["structure"] = dict(
        base["structure"], members=[dict(base["structure"]["members"][0], n2="zz")]
    )
    path = tmp_path / "bad.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(bad))
    res = cli("modes", str(path))
    assert res.code == 2 and "structure.members[0].n2: no node named 'zz'" in " ".join(
        res.err.split()
    )


def test_modes_and_simulate_commands(cli, tmp_path):
    res = cli("modes", "dual_side_truss", "--count", "6", "--json")
    rows = json.loads(res.out)
    assert res.code == 0 and len(rows) == 6
    assert set(rows[0]) >= {"frequency_hz", "kind", "damping_ratio"}
    assert {r["kind"] for r in rows} <= {"vertical", "lateral", "torsional", "axial", "local"}
    res = cli("simulate", "led_truss", "--out", str(tmp_path / "gt"))
    assert res.code == 0, res.err
    files = sorted(p.name for p in (tmp_path / "gt").iterdir())
    assert files == [".twin-folder.json", "ground_truth.npz", "markers.csv", "modes.json"]
    data = np.load(tmp_path / "gt" / "ground_truth.npz")
    assert data["marker_displacement_m"].shape == (1800, 16, 3)
    assert cli("simulate", "dual_side_truss").code == 2  # --out is required


def test_unknown_vehicle_class_is_one_line(cli, scene_copy):
    path = scene_copy("field_girder")
    path.write_text(path.read_text().replace('"three_axle_truck"', '"tank"'))
    res = cli("simulate", str(path), "--out", str(path.parent / "o"))
    assert res.code == 2
    assert "load.vehicles[0].vehicle_class: unknown 'tank'" in " ".join(res.err.split())


def test_bad_tap_node_names_the_file_and_field(cli, scene_copy):
    path = scene_copy("cc_truss")
    path.write_text(path.read_text().replace('"upper_right_4", "upper_left_4"', '"upper_9"'))
    res = cli("simulate", str(path), "--out", str(path.parent / "o"))
    line = " ".join(res.err.split())
    assert (
        res.code == 2 and f"{path}: load.tap_nodes[0]: the structure has no node 'upper_9'" in line
    )
    assert not (path.parent / "o").exists()


def test_contact_sensors_agree_with_the_marker_motion():
    sc = load_scene("cc_truss")
    gt, model, _ = simulate(sc)
    t_acc, acc = gt.sensors["accelerometer"]
    t_las, las = gt.sensors["laser"]
    assert np.diff(t_acc).mean() == pytest.approx(1 / 480) and len(t_acc) == 4800
    np.testing.assert_allclose(t_las, gt.times_s)
    # the laser reads the node under marker 4 (no jig offset): noise is 2 µm
    node = model.node("lower_right_4")
    truth = gt.node_displacement_m[:, node, 1]
    assert np.std(las - truth) == pytest.approx(2e-6, rel=0.1)
    # double-differentiating the displacement of the accelerometer node gives its reading
    n3 = model.node("lower_right_3")
    d = gt.node_displacement_m[:, n3, 1]
    acc_fd = np.gradient(np.gradient(d, 1 / 240), 1 / 240)
    late = slice(480, None)  # after the tap, where 240 Hz resolves the motion
    err = np.std(acc_fd[late] - acc[::2][late])
    assert err < 0.2 * np.std(acc[::2][late]) + 0.03
