"""Hostile input to the readers beside the scene file — ROI JSON, Photron headers, tracks
tables, output paths: each case one clean line naming the file and the field, exit 2, no
traceback (issue 30's corpus, the part these readers cover)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

GOOD_ROI = {"marker_id": 1, "x0": 0, "y0": 0, "width": 10, "height": 10}
HEADER = "Record Rate(fps) : 100\nImage Width : 16\nImage Height : 16\nColor Bit : 8\n"
TRACKS = "time_s,frame,marker,axis,position_px,px,mm,flags\n"

ROI_CASES = {
    "x0 1e400": ('[{"marker_id": 1, "x0": 1e400, "y0": 0, "width": 10, "height": 10}]', "x0"),
    "x0 Infinity": (
        '[{"marker_id": 1, "x0": Infinity, "y0": 0, "width": 10, "height": 10}]',
        "x0: inf is not a whole number",
    ),
    "x0 NaN": ('[{"marker_id": 1, "x0": NaN, "y0": 0, "width": 10, "height": 10}]', "x0"),
    "id as text": (json.dumps([{**GOOD_ROI, "marker_id": "1"}]), "marker_id: '1' is not"),
    "id as bool": (json.dumps([{**GOOD_ROI, "marker_id": True}]), "marker_id: True is not"),
    "x0 float": (json.dumps([{**GOOD_ROI, "x0": 0.5}]), "x0: 0.5 is not a whole number"),
    "negative id": (json.dumps([{**GOOD_ROI, "marker_id": -1}]), "marker_id: must be >= 0"),
    "negative width": (json.dumps([{**GOOD_ROI, "width": -10}]), "a positive size"),
    "huge width": (json.dumps([{**GOOD_ROI, "width": 10**12}]), "width: 1000000000000 is beyond"),
    "missing height": (
        json.dumps([{k: v for k, v in GOOD_ROI.items() if k != "height"}]),
        "height: missing",
    ),
    "unknown key": (json.dumps([{**GOOD_ROI, "colour": 1}]), "colour: unknown key"),
    "not a list": (json.dumps(GOOD_ROI), "expected a non-empty JSON list"),
    "entry a number": ("[3]", "an ROI is an object"),
    "duplicate id": (json.dumps([GOOD_ROI, GOOD_ROI]), "duplicate marker id 1"),
    "subset even": (json.dumps([{**GOOD_ROI, "subset_px": 8}]), "subset_px: must be odd"),
    "not JSON": ("[{", "cannot read ROIs"),
    "too many": (json.dumps([{**GOOD_ROI, "marker_id": i} for i in range(10_001)]), "10,001 ROIs"),
}

CIH_CASES = {
    "zero frames": ("Total Frame : 0\n", 512, "Total Frame: 0 (must be 1"),
    "negative frames": ("Total Frame : -5\n", 512, "Total Frame: -5"),
    "empty mraw": ("Total Frame : 2\n", 0, "holds 0 bytes, needs 512"),
    "short mraw": ("Total Frame : 4\n", 700, "holds 700 bytes, needs 1024"),
    "no frame count": ("", 512, "not a Photron .cih header"),
}

TRACK_CASES = {
    "no px or mm": ("time_s,frame,marker,axis,flags\n0,0,1,vertical,\n", "not a tracks table"),
    "text frame": (TRACKS + "0,x,1,vertical,3,0,0,\n", "line 2: frame: 'x' is not a whole"),
    "fractional frame": (TRACKS + "0,7.5,1,vertical,3,0,0,\n", "frame: '7.5' is not a whole"),
    "short row": (TRACKS + "0,0,1,vertical,3.0\n", "line 2: the row has a different number"),
    "inf value": (TRACKS + "0,0,1,vertical,3,0,inf,\n", "mm: 'inf' is not a finite number"),
    "text value": (TRACKS + "0,0,1,vertical,3,0,abc,\n", "mm: 'abc' is not a number"),
    "twice": (TRACKS + "0,0,1,vertical,3,0,1,\n0,0,1,vertical,3,0,2,\n", "given twice"),
    "empty file": ("", "not a tracks table"),
}


def _one_line(res, *words: str) -> None:
    assert res.code == 2, (res.code, res.out, res.err)
    assert "Traceback" not in res.out + res.err
    assert res.err.startswith("error: ") and res.err.count("\n") == 1, res.err
    for w in words:
        assert w in res.err, res.err


@pytest.fixture
def frames(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(2):
        cv2.imwrite(str(folder / f"f_{k}.png"), np.zeros((40, 40), np.uint8))
    return folder


@pytest.mark.parametrize("case", sorted(ROI_CASES))
def test_roi_files(cli, tmp_path, frames, case):
    text, expected = ROI_CASES[case]
    path = tmp_path / "rois.json"
    path.write_text(text)
    _one_line(
        cli("track", str(frames), "--rois", str(path), "--out", str(tmp_path / "t.csv")),
        "rois.json",
        expected,
    )
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("case", sorted(CIH_CASES))
def test_photron_headers(cli, tmp_path, case):
    extra, mraw_bytes, expected = CIH_CASES[case]
    (tmp_path / "rec.cih").write_text(HEADER + extra)
    (tmp_path / "rec.mraw").write_bytes(bytes(mraw_bytes))
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([GOOD_ROI]))
    res = cli(
        "track", str(tmp_path / "rec.cih"), "--rois", str(rois), "--out", str(tmp_path / "t.csv")
    )
    _one_line(res, "rec.", expected)


@pytest.mark.parametrize("case", sorted(TRACK_CASES))
def test_tracks_tables(cli, tmp_path, case):
    text, expected = TRACK_CASES[case]
    path = tmp_path / "tracks.csv"
    path.write_text(text)
    _one_line(cli("analyze", str(path), "--fs", "240"), "tracks.csv", expected)


def test_binary_bytes_as_tracks(cli, tmp_path):
    path = tmp_path / "tracks.csv"
    path.write_bytes(b"\x00\x01\x02\xff\xfe binary")
    _one_line(cli("analyze", str(path), "--fs", "240"), "not a text CSV (byte 3 is not UTF-8)")


def test_output_paths(cli, tmp_path, frames):
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([GOOD_ROI]))
    (tmp_path / "a_folder").mkdir()
    res = cli("track", str(frames), "--rois", str(rois), "--out", str(tmp_path / "a_folder"))
    _one_line(res, "--out", "is a folder")
    res = cli("track", str(frames), "--rois", str(rois), "--out", str(tmp_path / "none" / "t.csv"))
    _one_line(res, "--out", "is not a folder")


def test_a_record_rate_of_zero_is_said(cli, tmp_path):
    """A .cih whose Record Rate is 0 is tracked, and the empty time_s is said, not silent."""
    (tmp_path / "rec.cih").write_text(HEADER.replace("100", "0") + "Total Frame : 2\n")
    (tmp_path / "rec.mraw").write_bytes(bytes(512))
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([GOOD_ROI]))
    args = ["--rois", str(rois), "--out", str(tmp_path / "t.csv"), "--threshold", "10"]
    res = cli("track", str(tmp_path / "rec.cih"), *args)
    assert res.code == 0 and "time_s is left empty — give --fps" in " ".join(res.out.split())
    # blank frames and no θ: no level separates a target from its surround — said so
    blank = cli("track", str(tmp_path / "rec.cih"), *args[:4])
    _one_line(blank, "the ROIs of the first frame are uniform")


def _girder_with(edit) -> dict:
    from test_custom_structure import _girder

    data = _girder()
    edit(data["structure"])
    return data


STRUCTURE_CASES = {
    "density 0": (
        lambda st: st["materials"][0].update(density_kg_m3=0.0),
        "materials[0].density_kg_m3: Input should be greater than 0",
    ),
    "E 1e300": (
        lambda st: st["materials"][0].update(youngs_modulus_pa=1e300),
        "materials[0].youngs_modulus_pa: Input should be less than or equal to",
    ),
    "negative width": (
        lambda st: st["sections"].__setitem__(
            0, {"name": "box", "shape": "rectangle", "dims_m": {"width_m": -0.1, "height_m": 0.2}}
        ),
        "sections[0].dims_m.width_m: Input should be greater than 0",
    ),
    "zero area": (
        lambda st: st["sections"][0]["dims_m"].update(area_m2=0.0),
        "sections[0].dims_m.area_m2: Input should be greater than 0",
    ),
    "duplicate material": (
        lambda st: st["materials"].append(dict(st["materials"][0])),
        "materials[1].name: duplicate material name 'weathering'",
    ),
    "duplicate section": (
        lambda st: st["sections"].append(dict(st["sections"][0])),
        "sections[1].name: duplicate section name 'box'",
    ),
}


@pytest.mark.parametrize("case", sorted(STRUCTURE_CASES))
@pytest.mark.parametrize("command", ["modes", "scene check"])
def test_structure_tables(cli, tmp_path, case, command):
    """Nonsense in a custom structure's tables: refused by the validator (they were a
    ZeroDivisionError, a LinAlgError, modes at 10^150 Hz, or silently the last of two
    same-named rows)."""
    import tomli_w

    edit, expected = STRUCTURE_CASES[case]
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(_girder_with(edit)))
    _one_line(cli(*command.split(), str(path)), "bad.toml", expected)
