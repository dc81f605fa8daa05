"""Tracking: centroids of known images, flags, frame sources, and the closed loop
render → track → score against the ground truth."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from twin.errors import TwinError
from twin.tracking.centroid import (
    AT_EDGE,
    LOST,
    SATURATED,
    binary_moments,
    quality_flags,
    weighted_centroid,
)
from twin.tracking.rois import Roi, load_rois, overlapping, save_rois
from twin.tracking.sources import iter_frames
from twin.tracking.track import track

#: The real recordings, vendored with their MIT licence (tests/data/realdata/README.md).
REALDATA = Path(__file__).resolve().parent / "data" / "realdata"


def blurred_disk(cx: float, cy: float, radius: float, size: int = 120, peak: float = 120.0):
    yy, xx = np.mgrid[:size, :size]
    r = np.hypot(xx - cx, yy - cy)
    return np.clip((radius + 3 - r) / 6, 0, 1) * peak + 2  # a 6-px soft edge on 2 DN


@pytest.mark.parametrize(("cx", "cy"), [(60.0, 60.0), (57.3, 61.85), (63.71, 55.12)])
def test_centroids_of_a_known_disk(cx, cy):
    img = blurred_disk(cx, cy, 30.0)
    mom = binary_moments(img[None], 10.0)
    x, y = mom.centroid
    # binarisation "pixel-locks" the centroid by a few hundredths of a pixel
    assert x[0] == pytest.approx(cx, abs=0.05) and y[0] == pytest.approx(cy, abs=0.05)
    wx, wy = weighted_centroid(img[None], 2.0)
    assert wx[0] == pytest.approx(cx, abs=2e-3) and wy[0] == pytest.approx(cy, abs=2e-3)
    # Eq. (3.8): the binarised area's equivalent diameter; the soft edge crosses 10 DN at
    # r = 30 + 3 − 6·(8/120)
    assert mom.equivalent_diameter[0] == pytest.approx(2 * (33 - 0.4), abs=0.3)


def test_flags():
    empty = np.full((1, 40, 40), 2.0)
    sat = blurred_disk(20, 20, 8, 40, 300).clip(0, 255)[None]
    edge = blurred_disk(5, 20, 8, 40)[None]
    for img, flag in ((empty, LOST), (sat, SATURATED), (edge, AT_EDGE)):
        f = quality_flags(img, 10.0, binary_moments(img, 10.0))
        assert f[0] & flag


def test_tracking_a_moving_disk_with_nan_for_lost_frames():
    truth = [(50.0 + 0.37 * k, 60.0 - 0.21 * k) for k in range(10)]
    frames = []
    for k, (x, y) in enumerate(truth):
        f = blurred_disk(x, y, 20.0, 160).astype(np.uint8)
        if k == 4:
            f[:] = 2  # the marker is occluded in frame 4
        frames.append((k, f))
    tr = track(iter(frames), [Roi(7, 10, 10, 120, 120)], threshold_dn=10.0, chunk=3)
    assert np.isnan(tr.x_px[4, 0]) and tr.flags[4, 0] & LOST
    good = [k for k in range(10) if k != 4]
    np.testing.assert_allclose(tr.x_px[good, 0], [truth[k][0] for k in good], atol=0.08)
    np.testing.assert_allclose(tr.y_px[good, 0], [truth[k][1] for k in good], atol=0.08)
    wt = track(iter(frames), [Roi(7, 10, 10, 120, 120)], threshold_dn=10.0, method="weighted")
    np.testing.assert_allclose(wt.x_px[good, 0], [truth[k][0] for k in good], atol=0.02)


def test_roi_files(tmp_path):
    rois = [Roi(0, 0, 0, 50, 50), Roi(1, 40, 0, 50, 50), Roi(2, 200, 0, 30, 30)]
    assert overlapping(rois) == [(0, 1)]
    save_rois(rois, tmp_path / "r.json")
    assert load_rois(tmp_path / "r.json", (100, 300)) == rois
    with pytest.raises(TwinError, match="outside the 100×60 frame"):
        load_rois(tmp_path / "r.json", (60, 100))
    (tmp_path / "bad.json").write_text('[{"marker_id": 0, "x0": 1}]')
    with pytest.raises(TwinError, match=r"bad.json: \[0\].y0: missing"):
        load_rois(tmp_path / "bad.json")


def test_image_folder_with_a_wrong_frame_is_one_clear_error(tmp_path):
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"frame_{k:06d}.png"), np.zeros((40, 60), np.uint8))
    cv2.imwrite(str(tmp_path / "frame_000003.png"), np.zeros((41, 60), np.uint8))
    with pytest.raises(
        TwinError, match=r"frame_000003.png: frame of 60×41 px, the others are 60×40"
    ):
        list(iter_frames(tmp_path))


def test_real_recordings_are_read():
    frames = list(iter_frames(REALDATA / "data_showcase.cih"))
    assert len(frames) == 75 and frames[0][1].shape == (40, 640)
    video = list(iter_frames(REALDATA / "tacoma_bridge.mp4"))
    assert len(video) == 248 and video[0][1].shape == (250, 334)


def _write_mraw(folder: Path, frames: np.ndarray, bits: int) -> Path:
    """A .cih + .mraw pair written byte by byte the way Photron stores each depth (not
    with the reader's own unpacking)."""
    n, h, w = frames.shape
    cih = folder / f"rec{bits}.cih"
    cih.write_text(
        "#Camera Information Header\nRecord Rate(fps) : 2000\nSave Step : 1\n"
        f"Total Frame : {n}\nImage Width : {w}\nImage Height : {h}\nColor Bit : {bits}\n"
        "File Format : MRaw\n"
    )
    data = bytearray()
    for v in frames.reshape(-1).tolist() if bits != 12 else []:
        data += bytes([v]) if bits == 8 else int(v).to_bytes(2, "little")
    if bits == 12:
        flat = frames.reshape(-1).tolist()
        for a, b in zip(flat[::2], flat[1::2], strict=True):
            data += bytes([a >> 4, ((a & 0xF) << 4) | (b >> 8), b & 0xFF])
    cih.with_suffix(".mraw").write_bytes(bytes(data))
    return cih


@pytest.mark.parametrize("bits", [8, 12, 16])
def test_mraw_frames_keep_their_bit_depth(tmp_path, bits):
    rng = np.random.default_rng(bits)
    frames = rng.integers(0, 2**bits, size=(3, 6, 10))
    cih = _write_mraw(tmp_path, frames, bits)
    got = list(iter_frames(cih))
    assert [k for k, _ in got] == [0, 1, 2]
    np.testing.assert_array_equal(np.array([f for _, f in got]), frames)
    assert got[0][1].dtype == (np.uint8 if bits == 8 else np.uint16)
    cih.with_suffix(".mraw").write_bytes(b"\0" * 10)
    with pytest.raises(TwinError, match=rf"holds 10 bytes, needs .* at {bits} bits"):
        list(iter_frames(cih))


def test_a_12_bit_recording_is_tracked_and_flagged_at_4095(cli, tmp_path):
    """A bright disk moving 0.5 px per frame in a 12-bit MRAW: tracked at full depth (a
    disk at 3000 DN would read 255 if the frames were cut to 8 bits) and flagged saturated
    where it reaches 4095 DN, the 12-bit full scale."""
    yy, xx = np.mgrid[0:48, 0:64]
    frames = []
    for k, peak in enumerate((3000, 3000, 3000, 5000)):
        r = np.hypot(xx - 30 - 0.5 * k, yy - 24)
        frames.append(np.clip(100 + peak * np.clip(6.5 - r, 0, 1), 0, 4095))
    cih = _write_mraw(tmp_path, np.rint(frames).astype(int), 12)
    save_rois([Roi(0, 18, 12, 26, 24)], tmp_path / "r.json")
    out = tmp_path / "t.csv"
    res = cli(
        "track",
        str(cih),
        "--rois",
        str(tmp_path / "r.json"),
        "--out",
        str(out),
        "--method",
        "weighted",
        "--threshold",
        "1000",
    )
    assert res.code == 0, res.err
    assert "a Photron .cih/.mraw recording: 12-bit (saturation at 4095 DN)" in res.out
    rows = [r for r in csv.DictReader(out.open()) if r["axis"] == "lateral"]
    px = [float(r["px"]) if r["px"] else np.nan for r in rows]
    assert px[:3] == pytest.approx([0.0, 0.5, 1.0], abs=0.02)
    assert np.isnan(px[3]) and "saturated" in rows[3]["flags"]
    assert float(rows[1]["time_s"]) == pytest.approx(1 / 2000)


@pytest.fixture(scope="module")
def rendered_run(tmp_path_factory):
    """A short rendered run of the dual-side truss (the tap and its first 0.5 s)."""
    from twin.cli.main import main

    out = tmp_path_factory.mktemp("run") / "dual"
    try:
        main(
            [
                "render",
                "dual_side_truss",
                "--out",
                str(out),
                "--frames",
                "0:240",
                "--spp",
                "32",
                "--workers",
                "1",
            ]
        )
    except SystemExit as exc:
        assert exc.code in (0, None)
    return out


def test_closed_loop_render_track_score(rendered_run, cli):
    res = cli("score", str(rendered_run), "--json")
    assert res.code == 0, res.err
    data = json.loads(res.out)
    rows = data["markers"]
    assert len(rows) == 36 and data["frames"] == 240
    assert {"rmse_mm", "max_error_mm", "bias_mm", "noise_mm"} <= set(rows[0])
    moving = [r for r in rows if r["axis"] == "vertical" and r["true_peak_mm"] > 0.3]
    assert len(moving) >= 10  # the tap moves the chord markers by tenths of a mm
    assert max(r["rmse_mm"] for r in rows) < 0.02  # 0.2 px at 0.1 mm/px
    assert all(r["flagged"] == 0 for r in rows)
    assert (rendered_run / "score.png").exists()


def test_track_command_writes_the_tidy_table(rendered_run, cli, tmp_path):
    assert cli("track", str(rendered_run)).code == 0
    lines = (rendered_run / "tracks.csv").read_text().splitlines()
    assert lines[0] == "time_s,frame,marker,axis,position_px,px,mm,flags"
    assert len(lines) == 1 + 240 * 18 * 2
    # external frames need --rois
    res = cli("track", str(rendered_run / "frames"), "--out", str(tmp_path / "t.csv"))
    assert res.code == 2 and "--rois" in res.err
    save_rois([Roi(4, 600, 810, 110, 110)], tmp_path / "rois.json")
    res = cli(
        "track",
        str(rendered_run / "frames"),
        "--rois",
        str(tmp_path / "rois.json"),
        "--out",
        str(tmp_path / "t.csv"),
    )
    assert res.code == 0, res.err
    assert len((tmp_path / "t.csv").read_text().splitlines()) == 1 + 240 * 2


def test_compiled_kernel_equals_numpy_moments():
    from twin.tracking.kernels import batch_moments

    rng = np.random.default_rng(3)
    frames = rng.integers(0, 40, size=(5, 90, 130), dtype=np.uint8)
    frames[2, 30:50, 40:70] = 255
    rois = np.array([[3, 4, 60, 50], [50, 20, 70, 60]])
    mom, flags = batch_moments(frames, rois, 10.7, 255)
    for r, (x0, y0, w, h) in enumerate(rois):
        sub = frames[:, y0 : y0 + h, x0 : x0 + w]
        ref = binary_moments(sub, 10.7)
        np.testing.assert_array_equal(mom[:, r, 0], ref.m00)
        np.testing.assert_array_equal(mom[:, r, 1], ref.m10)
        np.testing.assert_array_equal(mom[:, r, 2], ref.m01)
        q = quality_flags(sub, 10.7, ref)
        np.testing.assert_array_equal(flags[:, r, 0] > 0, (q & SATURATED) > 0)
        np.testing.assert_array_equal(flags[:, r, 1] > 0, (q & AT_EDGE) > 0)


def test_dic_recovers_subpixel_shifts_of_a_rendered_target():
    from twin.backend import load_mitsuba
    from twin.render.appearance import render_appearances
    from twin.render.frames import fourier_shift
    from twin.render.sensor_model import SensorResponse
    from twin.scene import load_scene
    from twin.tracking.dic import dic_displacements
    from twin.tracking.facets import Facet

    mi = load_mitsuba("llvm_ad_mono")
    sc = load_scene("field_girder")
    sc = sc.model_copy(update={"markers": (sc.markers[4],)})
    img = render_appearances(mi, sc, spp=32)[0].image
    sensor = SensorResponse.from_scene(sc)
    rng = np.random.default_rng(0)
    shifts = [(0.0, 0.0), (0.25, 0.0), (0.5, -0.3), (1.3, 0.7), (-2.2, 1.6)]
    frames = []
    for dx, dy in shifts:  # moved the way frames move printed targets (no tracker's kernel)
        moved = fourier_shift(img, dx, dy)
        frames.append(sensor.expose(moved, sc.camera.exposure_s, rng))
    size = img.shape[0] // 2
    x0 = (img.shape[1] - size) // 2
    d, score, _ = dic_displacements(frames[0], frames, [Facet(4, x0, x0, size)], search_px=6)
    np.testing.assert_allclose(d[:, 0], shifts, atol=0.02)
    assert score.min() > 0.8
    # an occluded facet is NaN, not a wrong number
    blank = np.full_like(frames[0], 40)
    d2, _, flags = dic_displacements(frames[0], [blank], [Facet(4, x0, x0, size)], search_px=6)
    assert flags[0, 0] != 0
    assert np.isnan(d2).all()


def test_dic_on_the_real_beam_recording(cli, tmp_path):
    """The Photron recording of a vibrating beam: DIC follows it without losing it, and the
    motion is an oscillation of a few tenths of a pixel, as the footage shows."""
    save_rois([Roi(0, 280, 2, 36, 36)], tmp_path / "rois.json")
    out = tmp_path / "beam.parquet"
    res = cli(
        "track",
        str(REALDATA / "data_showcase.cih"),
        "--rois",
        str(tmp_path / "rois.json"),
        "--out",
        str(out),
        "--method",
        "dic",
    )
    assert res.code == 0, res.err
    import pyarrow.parquet as pq

    table = pq.read_table(out).to_pylist()
    v = np.array([r["px"] for r in table if r["axis"] == "vertical"])
    assert len(v) == 75 and np.isfinite(v).all()
    assert 0.1 < np.ptp(v) < 2.0
    spectrum = np.abs(np.fft.rfft(v - v.mean()))
    assert spectrum[1:].argmax() + 1 > 2  # an oscillation, not a drift


def test_lookup_table_scaling_is_close_to_the_projection(rendered_run, cli):
    """Eq. (3.12)'s look-up table s(D) against the exact per-marker conversion."""
    exact = json.loads(cli("score", str(rendered_run), "--json").out)["markers"]
    res = cli("score", str(rendered_run), "--scaling", "lut", "--json")
    lut = json.loads(res.out)
    assert res.code == 0 and lut["scaling"] == "lut"
    for a, b in zip(exact, lut["markers"], strict=True):
        assert b["rmse_mm"] == pytest.approx(a["rmse_mm"], rel=0.05, abs=2e-4)
    bad = cli("score", str(rendered_run), "--scaling", "magic")
    assert bad.code == 2 and "--scaling" in bad.err


def test_dic_on_the_beam_edges_against_an_edge_fit_and_lucas_kanade(cli, tmp_path):
    """Five points on the Photron beam's edge, 11 px subsets: the edge leaves the motion
    along it unobservable (flagged, NaN); the vertical motion follows an independent
    tracker made for edges — a least-squares fit of a blurred, pixel-integrated step to
    the column profile (tests/edge_model.py) — with gain 0.99–1.01, and OpenCV's
    Lucas–Kanade on the same points with correlation ≥ 0.99 and a gain 5–8 % under 1,
    because LK reads such sharp edges (fitted σ ≈ 0.5 px) high: 10–12 % on a synthetic
    copy with known motion (tests/test_dic.py). time_s comes from the .cih (15,000 fps
    saved every 100th frame: 150 frames/s)."""
    from edge_model import fit_edge

    frames = list(iter_frames(REALDATA / "data_showcase.cih"))
    grad = np.abs(np.gradient(frames[0][1].astype(float), axis=0))
    pts = [(x, int(np.argmax(grad[6:-6, x]) + 6)) for x in (100, 220, 340, 460, 580)]
    save_rois([Roi(i, x - 6, y - 6, 13, 13) for i, (x, y) in enumerate(pts)], tmp_path / "r.json")
    out = tmp_path / "beam.csv"
    args = ["--rois", str(tmp_path / "r.json"), "--out", str(out), "--method", "dic"]
    # sub-pixel motion: ±4 px of search (±10 reaches the beam's other, alike edge: ambiguous)
    res = cli(
        "track", str(REALDATA / "data_showcase.cih"), *args, "--subset-px", "11", "--search-px", "4"
    )
    assert res.code == 0, res.err
    assert "ill_conditioned" in res.out
    rows = list(csv.DictReader(out.open()))
    assert float(next(r for r in rows if r["frame"] == "1")["time_s"]) == pytest.approx(
        1 / 150, abs=1e-6
    )
    v = np.array(
        [
            [float(r["px"]) for r in rows if r["axis"] == "vertical" and int(r["marker"]) == i]
            for i in range(5)
        ]
    ).T
    lat = [float(r["px"]) for r in rows if r["axis"] == "lateral" and r["frame"] != "0"]
    assert np.isfinite(v).all() and np.isnan(lat).all()
    p0 = np.array(pts, np.float32).reshape(-1, 1, 2)
    lk = np.array(
        [
            (
                cv2.calcOpticalFlowPyrLK(frames[0][1], f, p0, None, winSize=(11, 11), maxLevel=0)[0]
                - p0
            ).reshape(-1, 2)[:, 1]
            for _, f in frames
        ]
    )
    for j, (x, y) in enumerate(pts):
        rows_px = np.arange(y - 4, y + 5, dtype=float)
        band = [f[y - 4 : y + 5, x - 5 : x + 6].astype(float).mean(axis=1) for _, f in frames]
        start = (y, 0.5, band[0][0], band[0][-1])
        edge = np.array([fit_edge(b, rows_px, start)[0] for b in band])
        edge -= edge[0]
        assert np.polyfit(edge, v[:, j], 1)[0] == pytest.approx(1.0, abs=0.02), j
        assert np.corrcoef(edge, v[:, j])[0, 1] >= 0.995, j
        assert 0.9 <= np.polyfit(lk[:, j], v[:, j], 1)[0] <= 0.97, j
        assert np.corrcoef(lk[:, j], v[:, j])[0, 1] >= 0.99, j


def test_dic_follows_the_tacoma_deck():
    """The 1940 film: camera moving, deck rolling, 16–28 px of motion, 21 px subsets and an
    incremental reference. Two textured deck points stay valid in every frame; the third,
    at the tower base (139, 95), which the far deck's roll covers in frames 113–173, in
    7 % (measured; it was 100 %, and 17 of its samples lay up to 16 px from where its first
    reference matched frame 0 again at ZNCC ≥ 0.95 — the incremental reference had
    followed the occluder; then 46 %: 96 samples, where the first reference matched the
    same frame (73) a median 12.7 px from it, are now withdrawn as `inconsistent` once the
    two references disagree). Every valid sample lies within 2 px of the drift-free
    first-reference match wherever that matches with ZNCC ≥ 0.95 (measured within 1.8 px;
    was up to 16 px), and none jumps by a search window (nothing pinned at the window's
    edge)."""
    from twin.tracking.dic import DicOptions, dic_displacements, track_dic
    from twin.tracking.facets import Facet

    frames = list(iter_frames(REALDATA / "tacoma_bridge.mp4"))
    pts = [(159, 105), (139, 95), (183, 66)]
    rois = [Roi(i, x - 10, y - 10, 21, 21) for i, (x, y) in enumerate(pts)]
    opts = DicOptions(subset_px=21, reference="incremental", min_zncc=0.7, search_px=10)
    tr = track_dic(frames, rois, options=opts)
    valid = np.isfinite(tr.x_px) & np.isfinite(tr.y_px)
    assert (valid.mean(axis=0)[[0, 2]] == 1.0).all() and 0.03 <= valid.mean(axis=0)[1] <= 0.2
    facets = [Facet(i, x - 10, y - 10, 21) for i, (x, y) in enumerate(pts)]
    first = DicOptions(subset_px=21, min_zncc=0.7)
    d, zncc, _ = dic_displacements(frames[0][1], [f for _, f in frames], facets, options=first)
    anchor = valid & (zncc >= 0.95) & np.isfinite(d[..., 0])
    off = np.hypot(
        tr.x_px - np.array(pts)[:, 0] - d[..., 0], tr.y_px - np.array(pts)[:, 1] - d[..., 1]
    )
    assert anchor.sum() > 250 and (off[anchor] < 2.0).all()
    jumps = np.hypot(np.diff(tr.x_px, axis=0), np.diff(tr.y_px, axis=0))
    assert np.nanmax(jumps) < opts.search_px
    moved = np.nanmax(tr.y_px, axis=0) - np.nanmin(tr.y_px, axis=0)
    assert (moved[[0, 2]] > 10).all()  # the deck moved (16–28 px), and was followed


def test_a_marker_lost_in_the_first_frame_keeps_its_record():
    """The rest position is the mean over the frames before the tap; a marker with no valid
    sample there is at rest where it is first seen (a run lost a whole marker's record to
    one saturated frame 0: 'no valid sample' for 720 frames)."""
    from twin.tracking.convert import quiet_frames, rest_position

    truth = np.array([10.0, 10.2, 10.1, 12.0, 11.0])
    values = np.stack([truth, truth + 5.0], axis=1)
    values[0, 0] = np.nan  # marker 0 saturated in frame 0
    rest = rest_position(values, slice(0, 1))
    assert rest.tolist() == [10.2, 15.0]
    values[:3, 0] = np.nan  # lost in every quiet frame: the first frame it is seen
    assert rest_position(values, slice(0, 2))[0] == 12.0
    assert np.isnan(rest_position(np.full((4, 1), np.nan), slice(0, 2))[0])
    from twin.scene import load_scene

    sc = load_scene("cc_truss")  # tap at 0.5 s, 240 fps, 2 ms: frames 0–118 are quiet
    assert quiet_frames(sc) == slice(0, 119)
    ambient = sc.model_copy(update={"load": sc.load.model_copy(update={"kind": "ambient"})})
    assert quiet_frames(ambient) == slice(0, 1)
    # the field girder: the truck sets off at 1.0 s (60 fps, 1 ms): frames 0–58 are quiet
    assert quiet_frames(load_scene("field_girder")) == slice(0, 59)


def test_jpeg_and_colour_frames_are_read_as_luminance(cli, tmp_path):
    """A folder of colour JPEG frames (a phone's or a machine-vision camera's export) is
    read, each frame as its luminance, and the summary says what was read (the folder was
    refused: "no PNG or TIFF frames"). A bright disk moved 0.5 / 0.25 px a frame, drawn
    8 × 8 supersampled independently of the tracker, is followed by the intensity-weighted
    centroid within 0.05 px through the JPEG compression."""
    import json

    import cv2

    frames = tmp_path / "jpg"
    frames.mkdir()
    truth = []
    for k in range(6):
        cx, cy = 60.3 + 0.5 * k, 58.7 + 0.25 * k
        yy, xx = np.mgrid[0 : 120 * 8, 0 : 128 * 8] / 8 + 1 / 16
        disk = (np.hypot(xx - cx, yy - cy) < 15).reshape(120, 8, 128, 8).mean(axis=(1, 3))
        grey = (200 * disk).astype(np.uint8)  # a dark surround, below θ = 10 DN
        colour = np.stack([grey, grey, grey], axis=-1)  # BGR: its luminance is grey itself
        cv2.imwrite(str(frames / f"img_{k:03d}.jpg"), colour, [cv2.IMWRITE_JPEG_QUALITY, 95])
        truth.append((cx - 0.5, cy - 0.5))  # pixel centres at integers
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([{"marker_id": 1, "x0": 30, "y0": 30, "width": 64, "height": 60}]))
    out = tmp_path / "t.csv"
    res = cli("track", str(frames), "--rois", str(rois), "--out", str(out), "--method", "weighted")
    assert res.code == 0, res.err
    assert "read a folder of 6 JPG frames, colour read as luminance: 8-bit" in res.out
    rows = [r.split(",") for r in out.read_text().splitlines()[1:]]
    x = np.array([float(r[4]) for r in rows if r[3] == "lateral"])
    y = np.array([float(r[4]) for r in rows if r[3] == "vertical"])
    t = np.array(truth)
    np.testing.assert_allclose(x - x[0], t[:, 0] - t[0, 0], atol=0.05)
    np.testing.assert_allclose(y - y[0], t[:, 1] - t[0, 1], atol=0.05)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "notes.txt").write_text("no frames")
    bad = cli("track", str(empty), "--rois", str(rois), "--out", str(tmp_path / "x.csv"))
    assert bad.code == 2 and "no image frames (looked for PNG, TIF, TIFF, JPG" in bad.err


def _draw_dots(folder, centres, shape, radius_px, frames, rng):
    """JPEG frames of dark printed dots on white: each dot's ink drawn 8 × 8 supersampled
    (in a window around it), blurred like a photograph (σ 1.5 px), 2 DN of noise, the
    dots jumping together up to 8 px a frame — nothing of the tracker's in the drawing.
    The true centres, (frames, dots, 2), pixel centres at integers."""
    import cv2
    from scipy.ndimage import gaussian_filter

    folder.mkdir()
    truth = []
    for k in range(frames):
        pos = centres + (rng.uniform(-8, 8, 2) if k else np.zeros(2))
        ink = np.zeros(shape)
        for cx, cy in pos:
            xa, ya = int(cx - radius_px) - 2, int(cy - radius_px) - 2
            n = int(2 * radius_px) + 5
            yy, xx = np.mgrid[0 : n * 8, 0 : n * 8] / 8 + 1 / 16 - 0.5
            disk = np.hypot(xx + xa - cx, yy + ya - cy) < radius_px
            ink[ya : ya + n, xa : xa + n] += disk.reshape(n, 8, n, 8).mean(axis=(1, 3))
        img = gaussian_filter(230 - 200 * ink, 1.5) + rng.normal(0, 2.0, ink.shape)
        cv2.imwrite(str(folder / f"{k:04d}.jpg"), np.clip(img, 0, 255).astype(np.uint8))
        truth.append(pos)
    return np.array(truth)


def _dot_errors(cli, folder, rois_file, truth, method):
    """RMS error (lateral, vertical) of a tracked dots folder's displacements from frame
    0 against the truth, and whether any sample was flagged; the track's stdout."""
    out = rois_file.parent / f"{method}.csv"
    args = ["track", str(folder), "--rois", str(rois_file), "--out", str(out)]
    res = cli(*args, *(["--method", method] if method != "binary" else []))
    assert res.code == 0, res.err
    rows = [r.split(",") for r in out.read_text().splitlines()[1:]]
    rms = []
    for axis, col in (("lateral", 0), ("vertical", 1)):
        got = np.array([[float(r[4]) for r in rows if r[3] == axis and int(r[2]) == i]
                        for i in range(truth.shape[1])]).T  # fmt: skip
        err = (got - got[0]) - (truth[:, :, col] - truth[0, :, col])
        rms.append(float(np.sqrt(np.mean(err**2))))
    return rms, any(r[7] for r in rows), " ".join(res.out.split())


def test_dark_printed_dots_in_jpeg_frames_by_default(cli, tmp_path):
    """A folder of JPEG frames of dark printed dots on white (a hand-pushed model: 32 px
    dots 80 px apart, :func:`_draw_dots`): default binary tracking (polarity read from the
    first frame, θ by Otsu) is valid in every frame and follows the truth within 0.08 px
    RMS (measured 0.056 / 0.069 px: the binarised edge's digitisation, see the next
    test), the intensity-weighted centroid on the same inverted frames within 0.02 px
    (measured 0.014 / 0.009 px), the ellipse fitted to the iso-contour at θ within
    0.015 px (measured 0.0074 / 0.0080 px: no pixel locking)."""
    import json

    centres = np.array([[50.3, 50.6], [130.7, 49.2], [210.2, 51.9]])
    truth = _draw_dots(tmp_path / "dots", centres, (100, 260), 16, 40, np.random.default_rng(4))
    rois = [
        {"marker_id": i, "x0": int(cx) - 34, "y0": 8, "width": 68, "height": 84}
        for i, (cx, _) in enumerate(centres)
    ]
    (tmp_path / "rois.json").write_text(json.dumps(rois))
    for method, bound in (("binary", 0.08), ("weighted", 0.02), ("ellipse", 0.015)):
        rms, flagged, text = _dot_errors(cli, tmp_path / "dots", tmp_path / "rois.json",
                                         truth, method)  # fmt: skip
        assert "dark targets, θ =" in text and "Otsu's level" in text
        assert not flagged and max(rms) < bound, (method, rms)
    bright = cli("track", str(tmp_path / "dots"), "--rois", str(tmp_path / "rois.json"),
                 "--out", str(tmp_path / "b.csv"), "--polarity", "bright")  # fmt: skip
    assert bright.code == 0 and "at_roi_edge" in bright.out  # the white surround, as before


def _digitisation_std_px(radius_px: float, rng, n: int = 600) -> float:
    """The binarised centroid's own limit: the per-axis std of the centroid of a sharp
    disk's pixels (pixel centres inside it) over random sub-pixel placements."""
    yy, xx = np.mgrid[0:160, 0:160].astype(float)
    err = []
    for cx, cy in rng.uniform(79, 80, (n, 2)):
        inside = np.hypot(xx - cx, yy - cy) < radius_px
        err.append(xx[inside].mean() - cx)
    return float(np.std(err))


def test_binary_dots_reach_the_digitisation_limit(cli, tmp_path):
    """The binarised centroid of a dot is the centroid of the pixels inside its
    iso-contour: a digitised disk, whose centroid scatters with the dot's sub-pixel
    placement — per axis 0.042 px for a 32 px dot, 0.029 px for 48 px, 0.027 px for 64 px
    (:func:`_digitisation_std_px`). A displacement from frame 0 carries two such errors
    (×√2): 0.059 px at 32 px, above the issue's 0.05 px; the default binary tracking
    meets 0.05 px from ~48 px dots. 64 px printed dots 160 px apart (the issue's model
    spacing), four folders of 40 JPEG frames: every sample valid, RMS ≤ 0.05 px over
    them (measured 0.034 / 0.041 px) and within 0.7–1.4× the limit √2 · 0.027 = 0.039 px.
    One folder's RMS varies with frame 0's own error, which every displacement shares:
    0.027–0.051 px over eight folders (mean 0.037)."""
    import json

    limit = np.sqrt(2) * _digitisation_std_px(32.0, np.random.default_rng(0))
    assert 0.03 < limit < 0.045, limit
    centres = np.array([[60.3, 60.6], [220.7, 59.2], [380.2, 61.9]])
    rois = [
        {"marker_id": i, "x0": int(cx) - 52, "y0": 8, "width": 104, "height": 106}
        for i, (cx, _) in enumerate(centres)
    ]
    (tmp_path / "rois.json").write_text(json.dumps(rois))
    squares = []
    for seed in (5, 6, 7, 8):
        folder = tmp_path / f"dots{seed}"
        truth = _draw_dots(folder, centres, (122, 444), 32, 40, np.random.default_rng(seed))
        rms, flagged, _ = _dot_errors(cli, folder, tmp_path / "rois.json", truth, "binary")
        assert not flagged
        squares.append(np.square(rms))
    pooled = np.sqrt(np.mean(squares, axis=0))
    assert pooled.max() <= 0.05, pooled
    assert ((0.7 * limit <= pooled) & (pooled <= 1.4 * limit)).all(), (pooled, limit)


def test_ellipse_fit_finds_the_centre_of_a_tilted_ellipse():
    """Points on an ellipse (10 × 6 px, turned 17°, centre (30.3, 20.7)): the direct fit's
    centre to 1e-9 px; too few points, or points on a line, give NaN rather than a guess."""
    from twin.tracking.ellipse import fit_ellipse_centre

    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    a, b, r = 10.0, 6.0, np.radians(17.0)
    x = 30.3 + a * np.cos(t) * np.cos(r) - b * np.sin(t) * np.sin(r)
    y = 20.7 + a * np.cos(t) * np.sin(r) + b * np.sin(t) * np.cos(r)
    cx, cy = fit_ellipse_centre(np.stack([x, y], axis=1))
    assert abs(cx - 30.3) < 1e-9 and abs(cy - 20.7) < 1e-9
    assert np.isnan(fit_ellipse_centre(np.stack([x, y], axis=1)[:5])[0])
    line = np.stack([np.arange(20.0), 2 * np.arange(20.0)], axis=1)
    assert np.isnan(fit_ellipse_centre(line)[0])


def test_the_summary_names_the_markers_that_are_mostly_flagged():
    """`twin track`'s second line: each marker measured on both axes in < 90 % of the
    frames, the worst first, with its most frequent flag; nothing where all are kept."""
    from twin.cli.tracking import _weak_markers
    from twin.tracking.centroid import ILL_CONDITIONED, LOW_CORRELATION
    from twin.tracking.tracks import Tracks

    x = np.ones((20, 3))
    flags = np.zeros((20, 3), int)
    x[:15, 1], flags[:15, 1] = np.nan, ILL_CONDITIONED  # 25 % valid
    x[:3, 2], flags[:3, 2] = np.nan, LOW_CORRELATION  # 85 % valid
    tracks = Tracks(np.arange(20), np.array([7, 8, 9]), x, np.ones((20, 3)), x, flags)
    assert _weak_markers(tracks) == (
        "valid in < 90 % of the frames: marker 8 25 % (ill_conditioned), "
        "marker 9 85 % (low_correlation)"
    )
    assert _weak_markers(tracks, shown=1).endswith("marker 8 25 % (ill_conditioned) and 1 more")
    x[:] = 1.0
    assert _weak_markers(Tracks(np.arange(20), np.array([7, 8, 9]), x, x, x, flags)) == ""
