"""Hostile input to every command beside ``twin track`` and ``twin analyze`` (those are in
test_hostile_readers.py): dataset manifests, sweep files, ``twin calibrate``'s parameters
and modes files, counting configurations, scene bounds, TOML depth, output paths and a
busy folder — each one clean line naming the file and the field, never a traceback, and
seeded fuzzing of the JSON readers (issue 30's corpus)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
import tomllib

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twin.analysis.modes_file import read_modes
from twin.errors import TwinError
from twin.scene.io import SCENES_DIR

SHA = "a" * 64


def _one_line(res, *words: str, code: int = 2) -> None:
    assert res.code == code, (res.code, res.out, res.err)
    assert "Traceback" not in res.out + res.err
    assert res.err.startswith("error: ") and res.err.count("\n") == 1, res.err
    for w in words:
        assert w in res.err, res.err


# -- dataset manifests ---------------------------------------------------------------------

MANIFEST_CASES = {
    "integer entry": ({"format_version": 1, "files": {"a.txt": 3}}, "expected {sha256, bytes}"),
    "no bytes": ({"format_version": 1, "files": {"a.txt": {"sha256": SHA}}}, "expected"),
    "files a list": ({"format_version": 1, "files": ["a.txt"]}, "files: not a mapping"),
    "files empty": ({"format_version": 1, "files": {}}, "files: empty"),
    "NUL in a name": (
        {"format_version": 1, "files": {"a\x00.txt": {"sha256": SHA, "bytes": 1}}},
        "is not a file name",
    ),
    "version 999": (
        {"format_version": 999, "files": {"a.txt": {"sha256": SHA, "bytes": 1}}},
        "format_version: 999 is newer",
    ),
    "version text": (
        {"format_version": "1", "files": {"a.txt": {"sha256": SHA, "bytes": 1}}},
        "format_version: '1' is not",
    ),
    "no version": ({"files": {"a.txt": {"sha256": SHA, "bytes": 1}}}, "not a twin dataset"),
    "short sha": (
        {"format_version": 1, "files": {"a.txt": {"sha256": "ab", "bytes": 1}}},
        "is not a SHA-256",
    ),
    "negative bytes": (
        {"format_version": 1, "files": {"a.txt": {"sha256": SHA, "bytes": -1}}},
        "bytes: -1 is not a size",
    ),
    "bytes bool": (
        {"format_version": 1, "files": {"a.txt": {"sha256": SHA, "bytes": True}}},
        "bytes: True is not a size",
    ),
    "extra key": (
        {"format_version": 1, "files": {"a.txt": {"sha256": SHA, "bytes": 1, "x": 0}}},
        "expected {sha256, bytes}",
    ),
    "a list": ([1, 2], "not a twin dataset manifest"),
}


@pytest.mark.parametrize("case", sorted(MANIFEST_CASES))
def test_manifests(cli, tmp_path, case):
    doc, expected = MANIFEST_CASES[case]
    ds = tmp_path / "ds"
    ds.mkdir()
    (ds / "a.txt").write_text("x")
    (ds / "manifest.json").write_text(json.dumps(doc))
    _one_line(cli("dataset", "verify", str(ds)), "manifest.json", expected, code=1)


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{"format_version": NaN, "files": {}}', "NaN is not a JSON number"),
        ("[" * 5000 + "]" * 5000, "nested deeper than 32 levels"),
        ("[", "not valid JSON"),
    ],
    ids=["NaN", "deep", "truncated"],
)
def test_manifest_text(cli, tmp_path, text, expected):
    (tmp_path / "manifest.json").write_text(text)
    _one_line(cli("dataset", "verify", str(tmp_path)), expected, code=1)


def test_a_folder_listed_as_a_file_is_corrupt(cli, tmp_path):
    (tmp_path / "sub").mkdir()
    doc = {"format_version": 1, "files": {"sub": {"sha256": SHA, "bytes": 1}}}
    (tmp_path / "manifest.json").write_text(json.dumps(doc))
    res = cli("dataset", "verify", str(tmp_path), "--json")
    assert res.code == 1 and json.loads(res.out)["corrupt"] == ["sub"]


# -- sweep files ---------------------------------------------------------------------------

SWEEP = 'base_scene = "cc_truss"\nkind = "optics"\nmarker = 4\nscores = ["blur_px"]\n'
BIG_GRID = "\n".join(
    f"{p} = [{', '.join(str(round(lo + i * 0.01, 2)) for i in range(40))}]"
    for p, lo in [("f_number", 8), ("distance_m", 5), ("focus_distance_m", 5), ("radiance", 1),
                  ("read_noise_e", 1), ("crosswind_m_s", 1), ("blur_px", 1)]
)  # fmt: skip

SWEEP_CASES = {
    "4e11 grid cases": (SWEEP + "[grid]\n" + BIG_GRID, "cases is beyond the 100,000"),
    "1e9 samples": (
        SWEEP + "[random]\nsamples = 1000000000\n[random.ranges]\nf_number = [11, 32]\n",
        "random.samples: Input should be less than or equal to 100000",
    ),
    "NaN value": (SWEEP + "[grid]\nf_number = [nan]\n", "grid.f_number[0]: Input should be a fin"),
    "string value": (SWEEP + '[grid]\nf_number = ["16"]\n', "grid.f_number[0]: Input should be"),
    "bool value": (SWEEP + "[grid]\nf_number = [true]\n", "grid.f_number[0]"),
    "negative distance": (SWEEP + "[grid]\ndistance_m = [-5.0]\n", "outside the physical range"),
    "Cn2 of 1": (SWEEP + "[grid]\ncn2_m23 = [1.0]\n", "cn2_m23: 1 is outside"),
    "missing marker": (
        SWEEP.replace("marker = 4", "marker = 99") + "[grid]\nf_number = [16.0]\n",
        "has no marker 99",
    ),
    "unknown parameter": (SWEEP + "[grid]\nfocal_m = [0.4]\n", "unknown parameter"),
    "unknown score": (SWEEP.replace('"blur_px"', '"accuracy"'), "unknown score"),
    "inverted range": (
        SWEEP + "[random]\nsamples = 3\n[random.ranges]\nf_number = [32, 11]\n",
        "below lower bound",
    ),
    "empty grid entry": (SWEEP + "[grid]\nf_number = []\n", "needs at least one value"),
    "not TOML": ("base_scene = ", "not valid TOML"),
    "deep TOML": ("a = " + "[" * 3000 + "]" * 3000 + "\n", "nested deeper than 32 levels"),
    "unknown base scene": (SWEEP.replace("cc_truss", "no_such_scene"), "no such scene file"),
}


@pytest.mark.parametrize("case", sorted(SWEEP_CASES))
def test_sweep_files(cli, tmp_path, case):
    text, expected = SWEEP_CASES[case]
    path = tmp_path / "s.toml"
    path.write_text(text)
    _one_line(cli("sweep", str(path), "--out", str(tmp_path / "out")), expected)
    assert not (tmp_path / "out").exists()  # refused before any case: nothing written


# -- twin calibrate ------------------------------------------------------------------------

LATERAL = [{"frequency_hz": 6.5, "direction": "lateral"}]
CALIBRATE_CASES = {
    "parameter twice": (["added_mass_kg=0:10", "added_mass_kg=0:20"], LATERAL, "given twice"),
    "outside the domain": (["added_mass_kg=-50:10"], LATERAL, "-50 is outside its domain"),
    "whole-number field": (["panels=4:10"], LATERAL, "a whole-number field"),
    "negative factor": (["stiffness:lower chord=-1:2"], LATERAL, "a stiffness factor is > 0"),
    "unknown field": (["no_field=0:1"], LATERAL, "not a numeric field"),
    "no =": (["added_mass_kg"], LATERAL, "is not NAME=LOW:HIGH"),
    "NaN bound": (["added_mass_kg=nan:1"], LATERAL, "is not NAME=LOW:HIGH"),
    "inverted bounds": (["added_mass_kg=5:1"], LATERAL, "is not below"),
    "text std": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "frequency_std_hz": "0.1"}],
        "modes[0].frequency_std_hz: '0.1' is not a finite number",
    ),
    "negative std": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "frequency_std_hz": -0.1}],
        "must be ≥ 0",
    ),
    "list shape": (["added_mass_kg=0:10"], [{"frequency_hz": 6.5, "shape": [1, 2]}], "shape"),
    "text shape": (["added_mass_kg=0:10"], [{"frequency_hz": 6.5, "shape": "abc"}], "shape"),
    "non-integer key": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "shape": {"a": {"vertical": 1.0}}}],
        "key 'a' is not a marker id",
    ),
    "text component": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "shape": {"1": {"vertical": "x"}}}],
        "shape[1].vertical: 'x' is not a finite number",
    ),
    "NaN component": (
        ["added_mass_kg=0:10"],
        '[{"frequency_hz": 6.5, "shape": {"1": {"vertical": NaN}}}]',
        "NaN is not a JSON number",
    ),
    "frequency bool": (["added_mass_kg=0:10"], [{"frequency_hz": True}], "True is not a finite"),
    "frequency 0": (["added_mass_kg=0:10"], [{"frequency_hz": 0}], "must be > 0"),
    "no frequency": (["added_mass_kg=0:10"], [{"shape": None}], "frequency_hz: missing"),
    "bad direction": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "direction": "up"}],
        "direction: 'up' is not one of",
    ),
    "credible text": (
        ["added_mass_kg=0:10"],
        [{"frequency_hz": 6.5, "credible": "yes"}],
        "credible: 'yes' is not true or false",
    ),
    "numbers list": (["added_mass_kg=0:10"], [6.5], "a mode is an object"),
    "no modes list": (["added_mass_kg=0:10"], {"modes": 3}, "no list of modes"),
    "1e400": (["added_mass_kg=0:10"], '[{"frequency_hz": 1e400}]', "1e400 is beyond a float"),
}


@pytest.mark.parametrize("case", sorted(CALIBRATE_CASES))
def test_calibrate_inputs(cli, tmp_path, case):
    params, modes, expected = CALIBRATE_CASES[case]
    path = tmp_path / "modes.json"
    path.write_text(modes if isinstance(modes, str) else json.dumps(modes))
    args = [a for p in params for a in ("--param", p)]
    _one_line(cli("calibrate", "dual_side_truss", *args, "--modes", str(path)), expected)


# -- counting configurations ---------------------------------------------------------------

COUNT_CASES = {
    "not JSON": ("{", "not valid JSON"),
    "a list": ("[1]", "not a counting configuration"),
    "no lanes": ('{"colour": 1}', "lanes: Field required"),
    "Infinity": ('{"min_width_px": Infinity}', "Infinity is not a JSON number"),
}


@pytest.mark.parametrize("case", sorted(COUNT_CASES))
def test_counting_configurations(cli, tmp_path, case):
    text, expected = COUNT_CASES[case]
    (tmp_path / "c.json").write_text(text)
    (tmp_path / "frames").mkdir()
    res = cli("traffic", "count", str(tmp_path / "frames"), "--out", str(tmp_path / "t.csv"),
              "--config", str(tmp_path / "c.json"))  # fmt: skip
    _one_line(res, "c.json", expected)


# -- scene bounds ----------------------------------------------------------------------------

BASE = tomllib.loads((SCENES_DIR / "cc_truss.toml").read_text())


def _set(section: str, field: str, value):
    def edit(d):
        d.setdefault(section, {})[field] = value

    return edit


def _markers(n: int):
    def edit(d):
        d["markers"] = [dict(d["markers"][1], id=i) for i in range(n)]

    return edit


def _duplicate_last_marker(d):
    d["markers"].append(copy.deepcopy(d["markers"][-1]))


SCENE_CASES = {
    "Cn2 of 1": (_set("atmosphere", "cn2_m23", 1.0), "atmosphere.cn2_m23: Input should be less"),
    "jig tilt 1000°": (_set("calibration", "jig_tilt_deg", 1000.0), "calibration.jig_tilt_deg"),
    "focal std 500 %": (_set("calibration", "focal_length_std", 5.0), "focal_length_std"),
    "roll 90°": (_set("calibration", "sensor_roll_deg", 90.0), "sensor_roll_deg"),
    "10,001 markers": (_markers(10_001), "markers: Tuple should have at most 10000 items"),
    "duplicate marker id": (_duplicate_last_marker, "duplicate marker id 8"),
}


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_scene_bounds(cli, tmp_path, case):
    edit, expected = SCENE_CASES[case]
    data = copy.deepcopy(BASE)
    edit(data)
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(data))
    _one_line(cli("scene", "check", str(path)), "s.toml", expected)


@pytest.mark.parametrize("command", ["scene check", "modes", "plan", "run"])
def test_deep_toml(cli, tmp_path, command):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    args = [*command.split(), str(path)] + (
        ["--out", str(tmp_path / "o")] if command == "run" else []
    )
    _one_line(cli(*args), "nested deeper than 32 levels")


# -- output folders --------------------------------------------------------------------------


def test_output_paths_the_system_refuses(cli, tmp_path):
    """Under a file, through a symlink loop: one line naming the path (was a traceback)."""
    (tmp_path / "a_file").write_text("x")
    res = cli("simulate", "cc_truss", "--out", str(tmp_path / "a_file" / "run"))
    _one_line(res, "a_file")
    os.symlink(tmp_path / "loop", tmp_path / "loop")
    _one_line(cli("simulate", "cc_truss", "--out", str(tmp_path / "loop" / "run")), "loop")
    res = cli("dataset", "generate", "cc_truss", "--out", str(tmp_path / "a_file" / "ds"))
    _one_line(res, "a_file")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through file permissions")
def test_a_read_only_folder(cli, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _one_line(cli("simulate", "cc_truss", "--out", str(ro / "run")), "Permission denied")
    finally:
        ro.chmod(0o755)


HOLD = """
import sys
from twin.jobs.folder import claim_folder
from twin.scene import load_scene
out = claim_folder(sys.argv[1], "run", load_scene("cc_truss"))
(out / "frame_000000.png").write_bytes(b"first")
print("claimed", flush=True)
sys.stdin.read()
"""


def test_a_busy_folder_is_refused_and_left_intact(cli, tmp_path):
    """Another process is writing a run into the folder: a second ``twin run`` into it is
    refused in one line and touches nothing (was: both ran, the second cleaning the
    first's files)."""
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "claimed"
        before = sorted(p.name for p in out.iterdir())
        res = cli("run", "cc_truss", "--out", str(out))
        _one_line(res, "is being written by another twin command", "`twin run`, process")
        assert sorted(p.name for p in out.iterdir()) == before
        assert (out / "frame_000000.png").read_bytes() == b"first"
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    # the first command ended (its lock went with it): the folder can be claimed again
    assert cli("simulate", "cc_truss", "--out", str(tmp_path / "sim")).code == 0


# -- seeded fuzzing of the JSON readers ------------------------------------------------------

JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(10**6), 10**6),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=6)),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                               max_size=3),
    max_leaves=6,
)  # fmt: skip
GOOD_SHAPE = {"1": {"lateral": 1.0, "vertical": -0.2}}
GOOD_MODES = [{"frequency_hz": 6.5, "frequency_std_hz": 0.05, "shape": GOOD_SHAPE}]
GOOD_MANIFEST = {"format_version": 1, "files": {"a.txt": {"sha256": SHA, "bytes": 1}}}


def _mutations(doc):
    """Paths of every value in ``doc`` (lists and mappings)."""
    out = [()]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += [(k, *p) for p in _mutations(v)]
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += [(i, *p) for p in _mutations(v)]
    return out


def _mutate(doc, path, value):
    doc = copy.deepcopy(doc)
    if not path:
        return value
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return doc


@pytest.mark.parametrize("reader", ["modes", "manifest"])
def test_fuzzed_json_inputs_give_one_line_or_a_result(cli, tmp_path, reader):
    """Seeded, bounded: 40 mutations per reader (any JSON value at any position of a good
    document): a clean one-line error or a result, both counted."""
    good = GOOD_MODES if reader == "modes" else GOOD_MANIFEST
    counts = {"inputs": 0, "clean_errors": 0, "accepted": 0}
    (tmp_path / "a.txt").write_text("x")

    slow = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]

    @settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=slow)
    @given(path=st.sampled_from(_mutations(good)), value=JSON_VALUES)
    def one(path, value):
        doc = _mutate(good, path, value)
        counts["inputs"] += 1
        if reader == "modes":  # the reader itself (a fit per accepted file would take minutes)
            (tmp_path / "m.json").write_text(json.dumps(doc))
            try:
                modes = read_modes(tmp_path / "m.json")
            except TwinError as exc:
                counts["clean_errors"] += 1
                assert "\n" not in str(exc) and str(exc).startswith(str(tmp_path))
            else:
                counts["accepted"] += 1
                assert all(m.frequency_hz > 0 for m in modes)
            return
        (tmp_path / "manifest.json").write_text(json.dumps(doc))
        res = cli("dataset", "verify", str(tmp_path), "--json")
        assert "Traceback" not in res.out + res.err
        if res.code == 0 or (res.code == 1 and res.out.strip()):
            counts["accepted"] += 1  # verified (or a file reported corrupt: a result)
        else:
            counts["clean_errors"] += 1
            assert res.err.startswith("error: ") and res.err.count("\n") == 1, res.err

    one()
    print(f"fuzz {reader}: {counts}")
    assert counts["inputs"] == 40 and counts["clean_errors"] > 0
