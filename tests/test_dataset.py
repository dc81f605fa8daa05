"""Datasets: layout, labels against the frames, resume after interruption, verify, reader."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import twin.dataset as td
from twin.dataset.generate import generate_dataset
from twin.dataset.truth import truth_arrays
from twin.render.params import RenderParams
from twin.scene import load_scene
from twin.structure.simulate import simulate
from twin.tracking.centroid import binary_moments, weighted_centroid

DATA = Path(__file__).parent / "data"
EXAMPLE_SCENE = DATA / "dataset_v1_scene.toml"
EXAMPLE = DATA / "dataset_v1"
FRAMES = "118:130"  # the tap at 0.5 s: the truss is moving in these frames


@pytest.fixture(scope="module")
def scene():
    return load_scene(EXAMPLE_SCENE)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, scene):
    out = tmp_path_factory.mktemp("ds") / "ds"
    generate_dataset(scene, out, RenderParams(frames=FRAMES, spp=16), zarr=True, chunk=4)
    return out


def test_layout_and_manifest(dataset):
    names = {p.relative_to(dataset).as_posix() for p in dataset.rglob("*") if p.is_file()}
    for required in (
        "dataset.json",
        "manifest.json",
        "scene.toml",
        "truth.nc",
        "truth.parquet",
        "truth.csv",
        "frames/frame_000118.png",
        "frames/frame_000129.png",
        "frames.zarr/.zarray",
        "truth.zarr/.zmetadata",
    ):
        assert required in names
    assert ".journal" not in names
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert set(manifest["files"]) == names - {"manifest.json"}
    rep = td.verify(dataset)
    assert rep.ok and rep.checked == len(names) - 1 and not rep.unlisted
    info = json.loads((dataset / "dataset.json").read_text())
    assert info["versions"]["mitsuba"] == "3.9.1" and info["config"]["seed"] == 0


def test_labels_match_the_frames(dataset, scene):
    """The labelled pixel centres are where a centroid finds the markers in the files."""
    ds = td.open(dataset)
    truth = ds.truth
    assert truth.sizes == {"frame": 12, "marker": 9, "xyz": 3, "uv": 2, "mode": 30}
    uv = truth["pixel_px"].values
    inside = [j for j in range(9) if 0 < uv[0, j, 1] < 1000]  # markers 3-8 are in the ROI
    assert inside == [3, 4, 5, 6, 7, 8]
    motion = np.ptp(uv[:, inside, 1], axis=0)
    assert motion.max() > 0.5  # the tap moves them by more than half a pixel
    weighted = np.zeros((len(ds.frames), len(inside), 2))
    for i, frame in enumerate(ds.frames):
        for n, j in enumerate(inside):
            u, v = np.round(uv[i, j]).astype(int)
            crop = frame[v - 50 : v + 50, max(u - 60, 0) : u + 60]
            m = binary_moments(crop[None], 10.0)
            cx, cy = m.centroid
            est = np.array([cx[0] + max(u - 60, 0), cy[0] + v - 50])
            # binarised moments are biased by < 0.15 px in absolute position (threshold)
            assert np.abs(est - uv[i, j]).max() < 0.2
            wx, wy = weighted_centroid(crop[None].astype(float), 2.5)
            weighted[i, n] = wx[0] + max(u - 60, 0), wy[0] + v - 50
    # the intensity-weighted centroid has no binarisation jitter: its absolute error is the
    # 16-spp Monte Carlo noise of the rendered shape — σ = 0.039 / 0.029 px (u / v) over 36
    # markers of six seeds, mean 0.003 / −0.005 px — so within 4σ, 0.15 px; and the motion
    # from the first frame (the same render moved) within 0.02 px
    assert np.abs(weighted - uv[:, inside]).max() < 0.15
    rel = (weighted - weighted[0]) - (uv[:, inside] - uv[0, inside])
    assert np.abs(rel).max() < 0.02


def test_truth_is_mid_exposure_and_consistent(dataset, scene):
    ds = td.open(dataset)
    t = ds.truth
    fps, exp = scene.camera.frame_rate_hz, scene.camera.exposure_s
    np.testing.assert_allclose(t["time_s"].values, np.arange(118, 130) / fps + exp / 2)
    np.testing.assert_allclose(
        t["position_m"].values - t["rest_position_m"].values[None],
        t["displacement_mm"].values * 1e-3,
        atol=1e-12,
    )
    roi = np.asarray(scene.sensor.roi_box[:2], float)
    np.testing.assert_allclose(t["sensor_pixel_px"].values - roi, t["pixel_px"].values)
    table = ds.table.to_pandas()
    assert len(table) == 12 * 9
    row = table[(table.frame == 125) & (table.marker == 4)].iloc[0]
    sel = t.sel(frame=125, marker=4)
    assert row.dy_mm == pytest.approx(float(sel["displacement_mm"].sel(xyz="y")))
    assert row.v_px == pytest.approx(float(sel["pixel_px"].sel(uv="v")))
    csv = (dataset / "truth.csv").read_text().splitlines()
    assert csv[0].split(",")[:3] == ["frame", "time_s", "marker"] and len(csv) == 12 * 9 + 1
    z = ds.frames.as_dask()
    assert z.shape == (12, 1000, 128)
    np.testing.assert_array_equal(np.asarray(z[5]), ds.frames[5])


def test_interrupted_generation_resumes_to_the_same_bytes(tmp_path, scene, dataset):
    out = tmp_path / "ds"

    def stop_after_five(stage, done, total):
        if stage == "frames" and done >= 4:  # the first batch of four is written
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate_dataset(
            scene,
            out,
            RenderParams(frames=FRAMES, spp=16),
            zarr=True,
            chunk=4,
            progress=stop_after_five,
        )
    assert not (out / "manifest.json").exists()  # an unfinished dataset has no manifest
    assert not any(p.name.endswith(".tmp") for p in out.rglob("*"))
    journal = (out / ".journal").read_text().split()
    assert journal.count("-") == 1  # one batch of four frames (and its Zarr chunk) done
    res = generate_dataset(scene, out, RenderParams(frames=FRAMES, spp=16), zarr=True, chunk=4)
    assert res["status"] == "resumed" and res["frames"] == 8
    a = json.loads((out / "manifest.json").read_text())["files"]
    b = json.loads((dataset / "manifest.json").read_text())["files"]
    assert a == b
    again = generate_dataset(scene, out, RenderParams(frames=FRAMES, spp=16), zarr=True, chunk=4)
    assert again["status"] == "complete" and again["frames"] == 0


def test_verify_reports_missing_and_corrupt(tmp_path, dataset, cli):
    copy = tmp_path / "copy"
    shutil.copytree(dataset, copy)
    (copy / "frames/frame_000120.png").unlink()
    data = bytearray((copy / "truth.parquet").read_bytes())
    data[100] ^= 0xFF
    (copy / "truth.parquet").write_bytes(bytes(data))
    (copy / "notes.txt").write_text("mine")
    rep = td.verify(copy)
    assert rep.missing == ["frames/frame_000120.png"]
    assert rep.corrupt == ["truth.parquet"]
    assert rep.unlisted == ["notes.txt"]
    r = cli("dataset", "verify", str(copy), "--json")
    assert r.code == 1
    assert json.loads(r.out)["missing"] == ["frames/frame_000120.png"]
    assert cli("dataset", "verify", str(dataset)).code == 0


def test_bad_input_one_line(tmp_path, dataset, cli):
    same = ("--zarr", "--spp", "16", "--chunk", "4")
    r = cli(
        "dataset", "generate", str(EXAMPLE_SCENE), "--out", str(dataset), *same, "--frames", "0:4"
    )
    assert r.code == 2 and "other settings (frames)" in r.err and "Traceback" not in r.err
    r = cli(
        "dataset", "generate", str(EXAMPLE_SCENE), "--out", str(tmp_path / "x"), "--format", "jpg"
    )
    assert r.code == 2 and "--format" in r.err
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "a.txt").write_text("x")
    r = cli("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(tmp_path / "busy"))
    assert r.code == 2 and "not a twin dataset" in r.err
    bad = tmp_path / "bad_frames"
    r = cli("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(bad), "--frames", "5:2")
    assert r.code == 2 and "--frames: '5:2' holds no frame (STOP 2 ≤ START 5)" in r.err
    assert not bad.exists()  # nothing written, so the corrected call is not refused
    r = cli("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(bad), "--frames", "0:99999")
    assert r.code == 2 and "--frames: '0:99999' is outside the record's 0:" in r.err
    r = cli("dataset", "verify", str(tmp_path / "busy"))
    assert r.code == 2 and "busy: not a twin dataset (no manifest.json" in r.err
    (tmp_path / "busy" / "dataset.json").write_text("{}")  # a dataset, interrupted
    r = cli("dataset", "verify", str(tmp_path / "busy"))
    assert r.code == 1 and "manifest.json: missing — the dataset is incomplete" in r.err
    r = cli("dataset", "info", str(tmp_path / "busy"))
    assert r.code == 2 and "not a twin dataset" in r.err


def test_tiff16(tmp_path, scene):
    out = tmp_path / "t16"
    generate_dataset(scene, out, RenderParams(frames="118:120", spp=16), fmt="tiff16")
    img = cv2.imread(str(out / "frames/frame_000119.tiff"), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint16 and img.shape == (1000, 128)
    assert img.max() > 255 * 64  # a 16-bit read-out of markers that peak near 200 DN at 8 bits
    ds = td.open(out)
    assert ds.scene.sensor.bit_depth == 16 and ds.frames[1].dtype == np.uint16


def test_stored_version_1_example_reads(scene):
    """A dataset written by layout version 1 (tests/data/dataset_v1) still opens, verifies
    and carries the ground truth of its scene."""
    ds = td.open(EXAMPLE)
    assert ds.format_version == 1 and ds.complete
    assert td.verify(EXAMPLE).ok
    gt, _, _ = simulate(ds.scene)
    expect = truth_arrays(gt, ds.scene, np.arange(118, 124))
    np.testing.assert_allclose(ds.truth["pixel_px"].values, expect["pixel_px"], atol=1e-9)
    # version 1 was written before mode shapes had a sign convention (an eigensolver's
    # signs change between LAPACK builds): its modal coordinates agree up to a sign per mode
    stored, now = ds.truth["modal_coordinate"].values, expect["modal_coordinate"]
    signs = np.sign(np.sum(stored * now, axis=0))
    # (modes the tap does not excite hold rounding noise, ~1e-14 of the largest)
    np.testing.assert_allclose(stored * signs, now, rtol=1e-9, atol=1e-9 * np.abs(now).max())
    assert len(ds.frames) == 6 and ds.frames[0].shape == (1000, 128)
    assert ds.frames.frame_numbers.tolist() == list(range(118, 124))


def test_overwrite_removes_only_the_datasets_own_files(tmp_path, cli):
    """``--overwrite`` never deletes a folder that is not a dataset, and on a dataset it
    removes the files the dataset wrote, keeping the user's — beside the dataset and inside
    its ``frames/`` — none of which the manifest lists (was: ``frames/`` removed whole, and
    top-level user files absorbed into the manifest)."""
    busy = tmp_path / "busy"
    (busy / "notes").mkdir(parents=True)
    (busy / "notes" / "keep.txt").write_text("mine")
    r = cli("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(busy), "--overwrite")
    assert r.code == 2 and "not a twin dataset" in r.err
    assert (busy / "notes" / "keep.txt").read_text() == "mine"
    out = tmp_path / "ds"
    args = ("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(out), "--spp", "8")
    assert cli(*args, "--frames", "118:120").code == 0
    (out / "my_notes.txt").write_text("mine")
    (out / "frames" / "my_crop.png").write_bytes(b"mine")
    assert cli(*args, "--frames", "118:119").code == 2  # other settings: refused
    assert cli(*args, "--frames", "118:119", "--overwrite").code == 0
    assert (out / "my_notes.txt").read_text() == "mine"
    assert (out / "frames" / "my_crop.png").read_bytes() == b"mine"
    frames = sorted(p.name for p in (out / "frames").iterdir())
    assert frames == ["frame_000118.png", "my_crop.png"]
    listed = json.loads((out / "manifest.json").read_text())["files"]
    assert "my_notes.txt" not in listed and "frames/my_crop.png" not in listed
    assert "frames/frame_000118.png" in listed and "scene.toml" in listed
    report = cli("dataset", "verify", str(out), "--json")
    assert report.code == 0 and sorted(json.loads(report.out)["unlisted"]) == [
        "frames/my_crop.png",
        "my_notes.txt",
    ]
    # a manifest emptied by hand is refused, not "ok"
    (out / "manifest.json").write_text('{"format_version": 1, "files": {}}')
    emptied = cli("dataset", "verify", str(out))
    assert emptied.code == 1 and "files: empty" in emptied.err
    r = cli("dataset", "generate", str(EXAMPLE_SCENE), "--out", str(out / "my_notes.txt"))
    assert r.code == 2 and "is a file" in r.err
