"""Scene files: the shipped ones validate and round-trip; bad ones give one clear line."""

from __future__ import annotations

import subprocess
import sys
import tomllib

import pytest

from twin.scene import load_scene, save_scene, scene_from_dict, scene_to_toml
from twin.scene.io import SCENES_DIR

SHIPPED = sorted(p.stem for p in SCENES_DIR.glob("*.toml"))


def test_the_thesis_setups_are_shipped():
    assert SHIPPED == [
        "cc_truss",
        "dual_side_truss",
        "field_girder",
        "field_girder_dual",
        "led_truss",
    ]
    counts = {name: len(load_scene(name).markers) for name in SHIPPED}
    assert counts == {"cc_truss": 9, "dual_side_truss": 18, "field_girder": 8,
                      "field_girder_dual": 15, "led_truss": 16}  # fmt: skip


@pytest.mark.parametrize("name", SHIPPED)
def test_round_trip(name, tmp_path):
    scene = load_scene(name)
    again = scene_from_dict(tomllib.loads(scene_to_toml(scene)))
    assert again == scene
    path = save_scene(scene, tmp_path / "out.toml")
    assert load_scene(path) == scene
    assert [p.name for p in tmp_path.iterdir()] == ["out.toml"]  # no temporary left behind


def _edit(path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


BAD = [
    # (edit: old → new, expected "field: reason" fragment)
    (
        ("focal_length_m = 0.41", "focal_length_m = -0.41"),
        "lens.focal_length_m: Input should be greater than 0",
    ),
    (
        ("f_number = 32.0", "f_number = 0.8"),
        "lens.f_number: Input should be greater than or equal to 1",
    ),
    (
        ("focus_distance_m = 9.3", "focus_distance_m = 0.3"),
        "lens.focus_distance_m: 0.3 m must exceed the focal length",
    ),
    (("f_number = 32.0", 'f_number = "F/32"'), "lens.f_number: Input should be a valid number"),
    (("[lens]", "[lens]\nzoom = 2"), "lens.zoom: unknown key"),
    (("offset_px = [648, 0]", "offset_px = [1400, 0]"), "sensor.roi: extends to 2152 px in width"),
    (
        ("attach_m = [0.025, 0.3, 7.802]", "attach_m = [0.025, 0.3, -7.802]"),
        "markers[1].attach_m: marker 1 lies behind the camera",
    ),
    (
        ('view = ["half_mirror", "plate_mirror"]', 'view = ["half_mirror", "plate"]'),
        "markers[9].view[1]: no mirror named 'plate'",
    ),
    (("id = 1\n", "id = 0\n"), "markers[1].id: duplicate marker id 0"),
    (
        ("exposure_s = 0.002", "exposure_s = 0.01"),
        "camera.exposure_s: 0.01 s is longer than one frame",
    ),
    (
        ("normal = [0.707107, 0, -0.707107]", "normal = [0, 0, 0]"),
        "mirrors[0].normal: must not be the zero vector",
    ),
    (("[camera]", "[camera\n"), "not valid TOML"),
]


@pytest.mark.parametrize(("edit", "expected"), BAD, ids=[b[1].split(":")[0] for b in BAD])
def test_bad_scene_gives_one_line(edit, expected, scene_copy, cli):
    path = scene_copy()
    _edit(path, *edit)
    res = cli("optics", "layout", str(path))
    assert res.code == 2
    line = " ".join(res.err.split())  # rich may wrap; the message is one logical line
    assert line.startswith(f"error: {path}: ")
    assert expected in line
    assert "Traceback" not in res.err and res.out == ""


def test_missing_scene(cli):
    res = cli("optics", "layout", "no/such/scene.toml")
    assert res.code == 2 and "no/such/scene.toml: no such scene file" in res.err


def test_no_traceback_in_a_real_process(scene_copy):
    path = scene_copy("cc_truss")
    _edit(path, "focal_length_m = 0.41", "focal_length_m = -1")
    proc = subprocess.run(
        [sys.executable, "-m", "twin", "scene", "check", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "lens.focal_length_m" in proc.stderr and "Traceback" not in proc.stderr


def test_scene_check_and_dump(cli, tmp_path):
    res = cli("scene", "check", *(str(SCENES_DIR / f"{n}.toml") for n in SHIPPED))
    assert res.code == 0 and res.out.count(": ok") == len(SHIPPED) == 5
    out = tmp_path / "filled.toml"
    assert cli("scene", "dump", "led_truss", "--out", str(out)).code == 0
    assert load_scene(out) == load_scene("led_truss")


def test_every_field_is_documented(cli):
    from twin.scene.models import field_reference

    rows = field_reference()
    assert len(rows) > 50
    assert [r["field"] for r in rows if not r["description"]] == []
    paths = {r["field"] for r in rows}
    assert {"lens.focal_length_m", "sensor.roi.size_px", "markers[].jig_offset_m"} <= paths
    res = cli("scene", "schema", "--json")
    assert res.code == 0 and '"Scene"' in res.out and "focal_length_m" in res.out


def test_a_beam_splitter_without_figures_is_fifty_fifty(tmp_path):
    """A user's beam splitter given no reflectance or transmittance is the thesis's 50/50
    plate (the plate mirror's 0.95 / 0 let no light through: every marker read 2 DN, the
    dark level); given figures are kept; the scene round-trips."""
    from twin.plan.brightness import marker_brightness

    sc = load_scene("cc_truss")
    data = sc.model_dump(mode="json")
    for key in ("reflectance", "transmittance"):
        del data["mirrors"][0][key]
    bare = scene_from_dict(data)
    assert (bare.mirrors[0].reflectance, bare.mirrors[0].transmittance) == (0.5, 0.5)
    assert [b.peak_dn for b in marker_brightness(bare)] == [
        b.peak_dn for b in marker_brightness(sc)
    ]
    data["mirrors"][0]["transmittance"] = 0.3
    assert scene_from_dict(data).mirrors[0].reflectance == 0.5
    assert scene_from_dict(data).mirrors[0].transmittance == 0.3
    path = save_scene(bare, tmp_path / "bare.toml")
    assert load_scene(path) == bare
    plate = {**data["mirrors"][0], "kind": "plate_mirror"}
    del plate["transmittance"]
    assert scene_from_dict({**data, "mirrors": [plate]}).mirrors[0].transmittance == 0.0
