"""Hostile input: every bad scene, option or frame gives one clean line and exit 2 (or a
correct result), never a traceback, a hang or a silently wrong answer."""

from __future__ import annotations

import copy
import json
import tomllib

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twin.scene.io import SCENES_DIR

BASE = tomllib.loads((SCENES_DIR / "dual_side_truss.toml").read_text())


def mutated(path: tuple, value) -> dict:
    d = copy.deepcopy(BASE)
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


DELETE = object()

CASES = [
    (("lens", "focal_length_m"), True, "lens.focal_length_m: Input should be a valid number"),
    (("lens", "focal_length_m"), "0.41", "lens.focal_length_m: Input should be a valid number"),
    (("sensor", "resolution_px"), ["2048", "2048"], "sensor.resolution_px[0]: Input should"),
    (("camera", "position_m"), [float("nan"), 1.0, -1.0], "camera.position_m[0]: Input should"),
    (("mirrors", 0, "normal"), [0.0, 0.0, 0.0], "mirrors[0].normal: must not be the zero vector"),
    (("load", "tap_direction"), [0.0, 0.0, 0.0], "load.tap_direction: must not be the zero"),
    (("load", "tap_force_n"), float("nan"), "load.tap_force_n: Input should be a finite"),
    (("load", "duration_s"), float("inf"), "load.duration_s: Input should be a finite"),
    (("load", "seed"), -1, "load.seed: Input should be greater than or equal to 0"),
    (("load", "tap_time_s"), 30.0, "load.tap_time_s: 30 s is at or after the end"),
    (("structure", "panels"), 10, "structure.deck_plates: the plates fit the 8-panel truss"),
    (("lens", "focal_lenght_m"), 0.41, "unknown key (did you mean 'focal_length_m'?)"),
    (("camera", "look_at_m"), BASE["camera"]["position_m"], "camera.look_at_m: coincides"),
    (("markers", 3, "node"), "nowhere", "markers[3].node: the structure has no node 'nowhere'"),
    (
        ("load", "tap_nodes"),
        ["upper_right_4", "no_such"],
        "load.tap_nodes[1]: the structure has no node",
    ),
]


@pytest.mark.parametrize(("path", "value", "message"), CASES, ids=[c[2][:40] for c in CASES])
def test_bad_scene_gives_one_clean_line(cli, tmp_path, path, value, message):
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(mutated(path, value)))
    res = cli("scene", "check", str(f))
    assert res.code == 2, res.out
    assert message in res.err and "Traceback" not in res.err
    assert res.err.strip().count("\n") == 0  # one line


def test_every_problem_is_listed_at_once(cli, tmp_path):
    d = mutated(("lens", "focal_lenght_m"), 0.41)
    d["camera"]["fram_rate_hz"] = 240.0
    d["sensor"]["pixel_pitch_m"] = "5.5e-6"
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(d))
    err = cli("scene", "check", str(f)).err
    assert err.index("fram_rate_hz: unknown key") < err.index("pixel_pitch_m")  # unknown first
    assert "focal_lenght_m: unknown key (did you mean 'focal_length_m'?)" in err


def test_duplicate_sensor_names_are_refused(cli, tmp_path):
    d = copy.deepcopy(BASE)
    d["contact_sensors"] = [{"name": "a", "kind": "laser", "node": "lower_right_4"}] * 2
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(d))
    res = cli("scene", "check", str(f))
    assert res.code == 2 and "contact_sensors[1].name: duplicate sensor name 'a'" in res.err


def test_missing_structure_section_is_named(cli, tmp_path):
    d = copy.deepcopy(BASE)
    del d["structure"]
    f = tmp_path / "nostructure.toml"
    f.write_text(tomli_w.dumps(d))
    res = cli("modes", str(f))
    assert res.code == 2 and "[structure]" in res.err  # not eaten as console markup


def test_folder_as_scene_is_named(cli, tmp_path):
    res = cli("scene", "check", str(tmp_path))
    assert res.code == 2 and "is a folder, not a scene file" in res.err


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("load", "duration_s"), 1e6, "load.duration_s: the record needs about"),
        (("structure", "segments"), 100_000, "structure.segments: the FE model would have"),
    ],
)
def test_work_too_large_for_this_machine_is_refused_up_front(cli, tmp_path, path, value, field):
    f = tmp_path / "big.toml"
    f.write_text(tomli_w.dumps(mutated(path, value)))
    res = cli("simulate", str(f), "--out", str(tmp_path / "out"))
    assert res.code == 2 and field in res.err and "Traceback" not in res.err
    assert "GiB" in res.err or "degrees of freedom" in res.err


def test_a_sensor_too_large_for_memory_is_refused_before_rendering(cli, tmp_path):
    d = copy.deepcopy(BASE)
    d["sensor"]["resolution_px"] = [100_000, 100_000]
    d["sensor"].pop("roi", None)
    d["load"]["duration_s"] = 1.0
    f = tmp_path / "big.toml"
    f.write_text(tomli_w.dumps(d))
    res = cli("render", str(f), "--out", str(tmp_path / "out"), "--frames", "0:1")
    assert res.code == 2 and "sensor.roi: one 100000 × 100000 px frame needs about" in res.err


@pytest.mark.parametrize("spp", ["0", "100000000"])
def test_render_settings_out_of_range(cli, tmp_path, spp):
    res = cli("render", "cc_truss", "--out", str(tmp_path / "o"), "--spp", spp)
    assert res.code == 2 and res.err.startswith("error: --spp:")
    res = cli("render", "cc_truss", "--out", str(tmp_path / "o"), "--seed", "-1")
    assert res.code == 2 and res.err.startswith("error: --seed:")


@pytest.mark.parametrize(
    "frame",
    [
        np.zeros((100, 100), np.uint8),
        np.full((100, 100), 255, np.uint8),
        np.tile(np.r_[np.zeros(50), np.full(50, 200)].astype(np.uint8), (100, 1)),
    ],
    ids=["black", "white", "edge"],
)
@pytest.mark.parametrize("n", [1, 3])
def test_dic_on_degenerate_references_flags_instead_of_raising(frame, n):
    from twin.tracking.centroid import ILL_CONDITIONED, LOST
    from twin.tracking.dic import track_dic
    from twin.tracking.rois import Roi

    tr = track_dic([(k, frame) for k in range(n)], [Roi(1, 10, 10, 60, 60)])
    assert tr.x_px.shape == (n, 1)
    if frame.std() == 0:  # blank: nothing to correlate
        assert np.isnan(tr.x_px).all() and (tr.flags == LOST).all()
    else:  # an edge: the position across it is measured, the one along it is not
        assert (tr.flags == ILL_CONDITIONED).all()
        assert np.isnan(tr.y_px).all() and np.allclose(tr.x_px, 39.0)


# -- fuzz: mutations of the scene schema --------------------------------------------------

VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**9), 10**9),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=4),
    st.just([0.0, 0.0, 0.0]),
    st.just(DELETE),
)


def _leaves(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, (*prefix, k))
    elif isinstance(d, list) and d and isinstance(d[0], dict):
        for i, v in enumerate(d):
            yield from _leaves(v, (*prefix, i))
    else:
        yield prefix


LEAVES = sorted(_leaves(BASE), key=str)


def test_fuzzed_scenes_give_a_clean_error_or_a_valid_scene(cli, tmp_path):
    """Seeded, bounded: 60 single-field mutations of the dual-side truss (types, NaN/inf,
    zero vectors, extremes, missing fields) through ``twin scene check`` — each a clean
    one-line error or a valid scene, and both outcomes occur (counted in this test, so
    the count cannot be skipped by running it alone)."""
    counts = {"inputs": 0, "clean_errors": 0, "accepted": 0}
    f = tmp_path / "fuzz.toml"

    @settings(
        max_examples=60,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(path=st.sampled_from(LEAVES), value=VALUES)
    def one(path, value):
        try:
            f.write_text(tomli_w.dumps(mutated(path, value)))
        except (TypeError, ValueError):  # not representable in TOML (None): nothing to test
            return
        res = cli("scene", "check", str(f))
        counts["inputs"] += 1
        assert "Traceback" not in res.err + res.out
        if res.code == 0:
            counts["accepted"] += 1
            assert res.out.strip().endswith("markers)")
        else:
            counts["clean_errors"] += 1
            assert res.code == 2 and res.err.startswith("error: ") and res.err.count("\n") == 1

    one()
    print(f"fuzz: {counts}")
    assert counts["inputs"] >= 40 and counts["clean_errors"] > 0 and counts["accepted"] > 0


# -- output folders owned by the command that writes them -----------------------------


def test_rerendering_fewer_frames_leaves_no_stale_frame(cli, tmp_path):
    out = tmp_path / "r"
    args = ("render", "cc_truss", "--out", str(out), "--spp", "4", "--workers", "1")
    assert cli(*args, "--frames", "0:4").code == 0
    assert cli("track", str(out)).code == 0  # tracks.csv joins the render's record
    (out / "notes.txt").write_text("mine")  # a user's file
    assert cli(*args, "--frames", "0:2", "--seed", "3").code == 0
    assert sorted(p.name for p in (out / "frames").iterdir()) == [
        "frame_000000.png",
        "frame_000001.png",
    ]
    assert not (out / "tracks.csv").exists()  # stale against the new frames: removed
    assert (out / "notes.txt").read_text() == "mine"  # never touched


def test_folders_of_other_commands_and_scenes_are_refused(cli, tmp_path):
    out = tmp_path / "gt"
    assert cli("simulate", "cc_truss", "--out", str(out)).code == 0
    res = cli("render", "cc_truss", "--out", str(out), "--frames", "0:1", "--spp", "4")
    assert res.code == 2 and "holds the output of `twin simulate`" in res.err
    res = cli("simulate", "led_truss", "--out", str(out))
    assert res.code == 2 and "holds the output of another scene ('" in res.err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "x.csv").write_text("1")
    res = cli("simulate", "cc_truss", "--out", str(foreign))
    assert res.code == 2 and "holds files twin did not write" in res.err
    assert (foreign / "x.csv").read_text() == "1"
    res = cli("simulate", "cc_truss", "--out", str(foreign / "x.csv"))
    assert res.code == 2 and "is a file, not a folder" in res.err


def test_an_interrupted_run_is_cleaned_before_the_rerun(tmp_path):
    """A run killed after writing some files (the record says incomplete) is rerun into a
    folder holding exactly a fresh run's files, not the killed run's leftovers."""
    from twin.jobs.folder import claim_folder, finish_folder
    from twin.scene import load_scene

    sc = load_scene("cc_truss")
    out = claim_folder(tmp_path / "run", "run", sc)
    (out / "frames").mkdir()
    (out / "frames" / "frame_000000.png").write_bytes(b"x")
    (out / "analysis_error.txt").write_text("stale")  # then the process is killed
    out = claim_folder(tmp_path / "run", "run", sc)
    assert sorted(p.name for p in out.rglob("*")) == [".twin-folder.json"]
    (out / "summary.json").write_text("{}")
    assert finish_folder(out) == ["summary.json"]


def test_tracking_inputs_that_do_not_fit_together(cli, tmp_path):
    import cv2

    frames = tmp_path / "fr"
    frames.mkdir()
    cv2.imwrite(str(frames / "f_000.png"), np.zeros((40, 40), np.uint8))
    cv2.imwrite(str(frames / "f_001.png"), np.full((40, 40), 300, np.uint16))
    rois = tmp_path / "rois.json"
    roi = {"marker_id": 1, "x0": 0, "y0": 0, "width": 10, "height": 10}

    def track():
        args = ["--rois", str(rois), "--out", str(tmp_path / "t.csv"), "--threshold", "10"]
        return cli("track", str(frames), *args)

    rois.write_text(json.dumps([roi, {**roi, "x0": 20}]))
    res = track()
    assert res.code == 2 and "[1].marker_id: duplicate marker id 1" in res.err
    rois.write_text(json.dumps([roi]))
    res = track()
    assert res.code == 2 and "f_001.png: pixel type 16-bit, the others are 8-bit" in res.err
    assert not (tmp_path / "t.csv").exists()


def test_an_unusable_scheduler_address(cli, tmp_path):
    sweep = SCENES_DIR.parent / "sweeps" / "optics_planning.toml"
    res = cli("sweep", str(sweep), "--out", str(tmp_path / "s"), "--scheduler", "notaurl")
    assert res.code == 2 and "--scheduler: cannot reach notaurl" in res.err
    (tmp_path / "f").write_text("x")
    res = cli("sweep", str(sweep), "--out", str(tmp_path / "f"))
    assert res.code == 2 and "is a file, not a folder" in res.err


def test_verify_refuses_a_manifest_that_points_outside(cli, tmp_path):
    ds = tmp_path / "ds"
    ds.mkdir()
    (ds / "a.txt").write_text("x")
    entry = {"sha256": "0" * 64, "bytes": 1}
    for rel in ("../x", "/etc/hostname"):
        manifest = {"format_version": 1, "files": {rel: entry}}
        (ds / "manifest.json").write_text(json.dumps(manifest))
        res = cli("dataset", "verify", str(ds))
        assert res.code == 1 and "points outside the dataset" in res.err
    res = cli("dataset", "verify", str(tmp_path / "nothing"))
    assert res.code == 2 and "no such dataset folder" in res.err


def test_a_record_shorter_than_the_analysis_windows(cli, tmp_path):
    """0.2 s (48 frames): shorter than a spectrogram bin and than SSI's block rows. The
    run still writes its summary, saying why no mode was identified."""
    d = tomllib.loads((SCENES_DIR / "cc_truss.toml").read_text())
    d["load"]["duration_s"], d["load"]["tap_time_s"] = 0.2, 0.05
    f = tmp_path / "short.toml"
    f.write_text(tomli_w.dumps(d))
    out = tmp_path / "run"
    res = cli("run", str(f), "--out", str(out), "--spp", "8", "--sample-every", "100")
    assert res.code == 0, res.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["modes"] == [] and any("too few" in p for p in summary["problems"])
    res = cli("analyze", str(out / "tracks.csv"), "--fs", "240")
    assert res.code == 2 and "samples are too few for 40 block rows" in res.err
