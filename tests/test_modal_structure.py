"""A structure given by another FE tool's modes (``[structure] kind = "modal"``): the
two-span continuous beam OpenSees computed (experiments/opensees_two_span.py, stored as
UFF in tests/data), driven by a tap and measured by the twin."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from twin.scene import load_scene, save_scene

DATA = Path(__file__).parent / "data"
MODES_FILE = DATA / "two_span_beam_modes.uff"


def _scene(tmp_path: Path, modal_file: str = "two_span_beam_modes.uff", seconds: float = 4.0):
    """The cc truss's camera and corner cubes on the two-span beam (nodes every 0.1 m from
    z = 7.1 m; the middle support at 9.1 m), a tap at z = 7.6 m; written beside a copy of
    the modes file, which the scene names relative to itself."""
    import shutil

    from twin.scene.models import Structure

    cc = load_scene("cc_truss")
    if modal_file == "two_span_beam_modes.uff":
        shutil.copy(MODES_FILE, tmp_path / modal_file)
    # the extents default to the file's nodes; given here where the file is not readable
    box = dict(length_m=4.0, width_m=0.06, height_m=0.02, origin_m=(0.0, 0.3, 7.1))
    box = {} if modal_file == "two_span_beam_modes.uff" else box
    st = Structure(
        kind="modal", modal_file=str(tmp_path / modal_file), modes=6, damping_ratio=0.01, **box
    )
    markers = tuple(
        m.model_copy(update={"node": None, "attach_m": (0.0, 0.3, m.attach_m[2])})
        for m in cc.markers
        if not m.fiducial
    )
    update = {"duration_s": seconds, "tap_nodes": ("6",), "tap_force_n": 100.0}
    load = cc.load.model_copy(update={**update, "tap_direction": (0.3, -1.0, 0.0)})
    sc = cc.model_copy(
        update={"structure": st, "markers": markers, "load": load, "contact_sensors": ()}
    )
    path = save_scene(sc, tmp_path / "two_span.toml")
    text = path.read_text().replace(str(tmp_path / modal_file), modal_file)
    path.write_text(text)  # relative to the scene file, as a user writes it
    return path


def test_twin_modes_equals_the_files_modes(cli, tmp_path):
    """``twin modes`` of the modal scene: the file's frequencies (OpenSees: 11.7266,
    18.3193, 25.7986, 40.3024, 46.9063, 59.3655 Hz …; the closed form of two pinned spans
    11.7267, 18.3192, 46.9066 Hz for the vertical ones) exactly as pyuff reads them, kinds
    from the shapes."""
    import pyuff

    scene = _scene(tmp_path)
    res = cli("modes", str(scene), "--json")
    assert res.code == 0, res.err
    rows = json.loads(res.out)
    stored = [s["freq"] for s in pyuff.UFF(str(MODES_FILE)).read_sets() if s["type"] == 55]
    assert [r["frequency_hz"] for r in rows] == stored  # all ten (--count 10)
    kinds = ["vertical", "vertical", "lateral", "lateral", "vertical", "vertical"]
    assert [r["kind"] for r in rows][:6] == kinds
    assert all(r["damping_ratio"] == 0.01 for r in rows)  # the file gives none: the scene's
    table = cli("modes", str(scene))
    assert table.code == 0 and "modes from two_span_beam_modes.uff" in table.out


def test_a_tap_on_the_modal_beam_is_identified_by_the_run(cli, tmp_path):
    """``twin run`` on the modal scene (4 s, a 100 N tap): the first three vertical modes
    of the OpenSees beam identified as credible within 1 % of the file's and MAC ≥ 0.95
    against its shapes at the markers."""
    scene = _scene(tmp_path)
    out = tmp_path / "run"
    res = cli("run", str(scene), "--out", str(out), "--spp", "16", "--sample-every", "960")
    assert res.code == 0, res.err
    summary = json.loads((out / "summary.json").read_text())
    fe_vertical = [m for m in summary["fe_modes"] if m["kind"] == "vertical"][:3]
    for fe in fe_vertical:
        near = [m for m in summary["modes"]
                if abs(m["frequency_hz"] / fe["frequency_hz"] - 1) < 0.01]  # fmt: skip
        assert near, (fe, [m["frequency_hz"] for m in summary["modes"]])
        assert max(m["mac"] for m in near) >= 0.95


def test_bad_modal_files_are_one_line(cli, tmp_path):
    """A missing file, a JSON model with a bad field, a shape at a node that is not
    there: one line naming the file and the field; a modal_file on another kind, or a
    modal kind without one, is refused by the scene check."""
    from pydantic import ValidationError

    from twin.scene.models import Structure

    missing = _scene(tmp_path, "nowhere.uff")
    res = cli("modes", str(missing))
    assert res.code == 2 and "no such modal file" in res.err and "modal_file" in res.err
    bad = {"nodes": [{"name": "A", "xyz_m": [0, 0.3, 7.1]}, {"name": "B", "xyz_m": [0, 0.3, 9.1]}],
           "modes": [{"frequency_hz": "ten", "shape": {"A": [0, 1, 0]}}]}  # fmt: skip
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    res = cli("modes", str(_scene(tmp_path, "bad.json")))
    assert res.code == 2 and "modes[0].frequency_hz: 'ten' is not a number" in res.err
    bad["modes"][0] = {"frequency_hz": 10.0, "shape": {"C": [0, 1, 0]}}
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    res = cli("modes", str(_scene(tmp_path, "bad.json")))
    assert res.code == 2 and "node 'C' is not among the nodes" in res.err
    with pytest.raises(ValidationError, match="modal_file"):
        Structure(kind="modal")
    with pytest.raises(ValidationError, match="modal_file"):
        Structure(kind="warren_truss", length_m=4, width_m=0.3, height_m=0.2,
                  modal_file=str(MODES_FILE))  # fmt: skip


def test_a_json_modal_model_gives_the_same_modes(tmp_path):
    """The same beam as a JSON modal model (shapes scaled by a modal mass of 4 kg, so
    divided by 2 when read): the same frequencies and mass-normalised shapes."""
    from twin.scene.modal_file import read_modal_file

    uff = read_modal_file(MODES_FILE)
    doc = {
        "nodes": [{"name": n, "xyz_m": list(map(float, x))}
                  for n, x in zip(uff.node_names, uff.xyz_m, strict=True)],
        "modes": [{"frequency_hz": float(f), "modal_mass_kg": 4.0,
                   "shape": {n: list(map(float, 2 * uff.shapes[i, :, j]))
                             for i, n in enumerate(uff.node_names)}}
                  for j, f in enumerate(uff.frequencies_hz)],
    }  # fmt: skip
    (tmp_path / "beam.json").write_text(json.dumps(doc))
    back = read_modal_file(tmp_path / "beam.json")
    np.testing.assert_array_equal(back.frequencies_hz, uff.frequencies_hz)
    np.testing.assert_allclose(back.shapes, uff.shapes, rtol=1e-12, atol=1e-15)
    assert np.isnan(back.damping_ratios).all()


def test_a_car_crossing_the_modal_beam_runs_along_its_nodes(tmp_path):
    """Traffic on a structure whose nodes have no deck-line names (another tool's nodes
    "1" … "41"): the axles run along the line the nodes form (it crashed with an
    IndexError before). A 1.5 t car at 10 m/s: the marker at the first span's middle
    deflects most when the front axle (55 %, 8.09 kN) is over it, 0.6 s after the car's
    entry at 0.5 s, by about the static deflection of two continuous spans under a point
    load mid-span, 23PL³/(1536 EI) = 157 mm (dynamic amplification and the rear axle on
    the span: measured 163 mm at 0.58 s)."""
    from twin.scene.models import Vehicle
    from twin.structure.simulate import simulate

    sc = load_scene(_scene(tmp_path, seconds=2.0))
    car = Vehicle(vehicle_class="car", speed_m_s=10.0, entry_time_s=0.5, lane_x_m=0.0, direction=1)
    load = sc.load.model_copy(update={"kind": "traffic", "vehicles": (car,)})
    gt, _, _ = simulate(sc.model_copy(update={"load": load}))
    j = [m.id for m in sc.markers].index(2)  # the marker at z = 8.1 m
    y = gt.marker_displacement_m[:, j, 1]
    ei = 210e9 * 0.044 * 0.02**3 / 12
    static = 23 * 0.55 * 1500 * 9.80665 * 2.0**3 / (1536 * ei)
    assert 0.9 * static <= -y.min() <= 1.25 * static, (-y.min(), static)
    assert 0.55 <= gt.times_s[np.argmin(y)] <= 0.75
