"""Lens distortion (Brown–Conrady) and camera calibration: the model inverted to 1e-9, a
checkerboard drawn here (supersampled, undistorted by Newton's method — not by OpenCV) and
calibrated by `twin camera calibrate`, `twin track --camera` undistorting tracked positions,
and the render placing markers where the distorting lens images them."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from board import board_image, rays, rotation

from twin.optics.distortion import (
    BrownConrady,
    distort_normalised,
    distort_px,
    undistort_normalised,
    undistort_px,
)

LENS = BrownConrady(k1=-0.18, k2=0.09, p1=4e-4, p2=-3e-4)
SIZE, F_PX = (640, 480), 560.0
CENTRE = (322.5, 236.0)


def test_distortion_round_trips():
    """Undistort ∘ distort is the identity over the whole frame (corners included) to 1e-9 px,
    and the forward model is OpenCV's (projectPoints with the same coefficients)."""
    import cv2

    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], SIZE, size=(500, 2))
    back = distort_px(undistort_px(uv, LENS, F_PX, CENTRE), LENS, F_PX, CENTRE)
    assert np.abs(back - uv).max() < 1e-9
    xy = rng.uniform(-0.6, 0.6, size=(200, 2))
    np.testing.assert_allclose(
        undistort_normalised(distort_normalised(xy, LENS), LENS), xy, atol=1e-11
    )
    k = np.array([[F_PX, 0, CENTRE[0]], [0, F_PX, CENTRE[1]], [0, 0, 1.0]])
    pts = np.concatenate([xy, np.ones((len(xy), 1))], axis=1)
    cv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, LENS.opencv)
    np.testing.assert_allclose(
        cv.reshape(-1, 2), distort_px(xy * F_PX + CENTRE, LENS, F_PX, CENTRE), atol=1e-6
    )


#: The 9 x 6 board (0.02 m squares) 0.4 m away over a 3 x 3 grid of the frame, tilted ±10°,
#: three views tilted 20–28° and four into the frame's corners (rx, ry, rz degrees; tx,
#: ty, tz metres).
SQUARE_M = 0.02
POSES = (
    [
        ((10 * (-1) ** k, 10 * (-1) ** (k // 3), 5 * (k % 3 - 1)), (tx, ty, 0.4))
        for k, (tx, ty) in enumerate(
            [(x, y) for y in (-0.15, -0.07, 0.01) for x in (-0.2, -0.1, 0.0)]
        )
    ]
    + [
        ((25, 0, 0), (-0.1, -0.07, 0.42)),
        ((0, 28, 10), (-0.1, -0.07, 0.42)),
        ((-20, -20, -25), (-0.08, -0.06, 0.45)),
    ]
    + [
        ((8 * sy, -8 * sx, 0), (tx, ty, 0.4))
        for sx, tx in ((-1, -0.225), (1, 0.04))
        for sy, ty in ((-1, -0.17), (1, 0.045))
    ]
)


@pytest.fixture(scope="module")
def boards(tmp_path_factory):
    from PIL import Image

    folder = tmp_path_factory.mktemp("boards")
    ideal = rays(SIZE[::-1], F_PX, CENTRE, LENS, n=5)
    for i, (angles, t) in enumerate(POSES):
        r = rotation(*np.radians(angles))
        img = board_image(ideal, r, np.array(t), (10, 7), SQUARE_M)
        Image.fromarray(img).save(folder / f"board_{i:02d}.png")
    return folder


def _calibrate(cli, boards, out, board: str = "9x6", square: str = "0.02", *extra: str):
    """``twin camera calibrate BOARDS --board B --square-m S [extra] --out OUT``."""
    args = ("--board", board, "--square-m", square, *extra, "--out", str(out))
    return cli("camera", "calibrate", str(boards), *args)


def test_calibrate_recovers_the_lens(cli, boards, tmp_path):
    """16 drawn views (k3 held at 0, as it is): k1 and k2 within 2 %, the focal length
    within 0.2 %, and planar grids undistorted by the result straight (a homography) to
    0.05 px wherever the boards reached."""
    import cv2

    out = tmp_path / "camera.json"
    res = _calibrate(cli, boards, out, "9x6", str(SQUARE_M), "--radial-terms", "2")
    assert res.code == 0, res.err
    cal = json.loads(out.read_text())
    d = cal["distortion"]
    assert d["k1"] == pytest.approx(LENS.k1, rel=0.02)
    assert d["k2"] == pytest.approx(LENS.k2, rel=0.02)
    assert cal["focal_px"][0] == pytest.approx(F_PX, rel=2e-3)
    from twin.tracking.camera_calibration import load_camera

    got = load_camera(out)
    # a pinhole images a plane by a homography: undistorted, the true (distorted) images of
    # planar grids — a dense one filling the frame and each view's tilted board — must fit
    # one to 0.05 px (the calibration's own focal length and centre, which a rotation of
    # the camera can trade against each other, do not enter), wherever the views covered
    # the frame (a calibration says nothing beyond its boards: the convex hull of every
    # view's board, 76 % of the frame here)
    from PIL import Image

    from twin.tracking.camera_calibration import board_corners

    seen = np.concatenate(
        [board_corners(np.asarray(Image.open(f)), (9, 6)) for f in sorted(boards.iterdir())]
    )
    hull = cv2.convexHull(seen.astype(np.float32))
    grids = [((0.0, 0.0, 0.0), (-0.26, -0.2, 0.4), np.mgrid[0:0.52:0.01, 0:0.4:0.01])]
    grids += [(a, t, np.mgrid[0.02:0.19:0.02, 0.02:0.13:0.02]) for a, t in POSES]
    worst = 0.0
    for angles, t, g in grids:
        plane = np.stack([g[0].ravel(), g[1].ravel(), np.zeros(g[0].size)], axis=1)
        pc = plane @ rotation(*np.radians(angles)).T + np.array(t)
        uv = distort_px(pc[:, :2] / pc[:, 2:3] * F_PX + CENTRE, LENS, F_PX, CENTRE)
        inside = np.array(
            [cv2.pointPolygonTest(hull, (float(a), float(b)), False) >= 0 for a, b in uv]
        )
        flat = got.undistort(uv[inside])
        h, _ = cv2.findHomography(plane[inside, :2], flat, 0)
        mapped = cv2.perspectiveTransform(plane[inside, None, :2], h).reshape(-1, 2)
        worst = max(worst, float(np.abs(mapped - flat).max()))
    assert worst < 0.05, worst
    assert cv2.contourArea(hull) > 0.75 * SIZE[0] * SIZE[1]
    assert "k1" in res.out and "views" in res.out


def test_calibrate_refuses_what_it_cannot_use(cli, boards, tmp_path):
    out = tmp_path / "c.json"
    bad = _calibrate(cli, boards, out, "7x7")
    assert bad.code == 2 and bad.err.startswith("error: ") and "found in 0 of 16 frames" in bad.err
    assert not out.exists()
    for board in ("9", "9x0", "axb"):
        r = _calibrate(cli, boards, out, board)
        assert r.code == 2 and "--board" in r.err
    r = _calibrate(cli, boards, out, "9x6", "-1")
    assert r.code == 2 and "--square-m" in r.err
    r = _calibrate(cli, boards, out, "9x6", "0.02", "--radial-terms", "4")
    assert r.code == 2 and "--radial-terms" in r.err


def test_track_undistorts_with_a_camera_file(cli, tmp_path):
    """A bright spot drawn through the distorting lens (every sub-sample's ray traced back
    to the spot's plane, facing the camera) moving across the frame's outer third:
    `twin track --camera` puts every position within 0.05 px of where an ideal pinhole
    images the spot's centre; without the camera file the positions are off by the lens's
    distortion (> 5 px there)."""
    from PIL import Image

    from twin.tracking.camera_calibration import CameraCalibration, save_camera

    ideal = rays(SIZE[::-1], F_PX, CENTRE, LENS, n=4)
    frames = tmp_path / "frames"
    frames.mkdir()
    centres = np.array([[0.30 + 0.01 * k, 0.24 - 0.006 * k] for k in range(6)])  # normalised
    for k, c in enumerate(centres):
        r2 = (ideal[..., 0] - c[0]) ** 2 + (ideal[..., 1] - c[1]) ** 2
        glow = np.exp(-r2 / (2 * 0.008**2)).mean(axis=-1)  # a Gaussian spot, σ 4.5 px
        Image.fromarray(np.rint(glow * 220).astype(np.uint8)).save(frames / f"f{k:02d}.png")
    truth = centres * F_PX + CENTRE
    rois = [{"marker_id": 1, "x0": 470, "y0": 330, "width": 70, "height": 70}]
    (tmp_path / "rois.json").write_text(json.dumps(rois))
    cam = tmp_path / "camera.json"
    save_camera(CameraCalibration(SIZE, (F_PX, F_PX), CENTRE, LENS), cam)
    got = {}
    for name, extra in (("undistorted", ["--camera", str(cam)]), ("raw", [])):
        out = tmp_path / f"{name}.csv"
        args = ["track", str(frames), "--rois", str(tmp_path / "rois.json"), "--out", str(out)]
        res = cli(*args, "--method", "weighted", "--fps", "10", *extra)
        assert res.code == 0, res.err
        rows = list(csv.DictReader(out.open()))
        u = [float(r["position_px"]) for r in rows if r["axis"] == "lateral"]
        v = [float(r["position_px"]) for r in rows if r["axis"] == "vertical"]
        got[name] = np.stack([u, v], axis=1)
    assert np.abs(got["undistorted"] - truth).max() < 0.05
    assert np.abs(got["raw"] - truth).max() > 5.0
    bad = cli(
        "track",
        str(frames),
        "--rois",
        str(tmp_path / "rois.json"),
        "--out",
        str(tmp_path / "x.csv"),
        "--camera",
        str(tmp_path / "rois.json"),
    )
    assert bad.code == 2 and bad.err.startswith("error: ") and "rois.json" in bad.err


def test_the_render_places_markers_where_the_lens_distorts_them(cli, tmp_path):
    """Random LED truss 1036 (69 mm lens) with strong barrel distortion (k1 = −8): the
    markers' images sit up to ~12 px from where a pinhole puts them; `twin run` tracks every
    axis in every frame, at rest within 0.1 px of the distorted projection, and its RMSE
    stays that of the undistorted scene (the conversion uses the lens's own Jacobian)."""
    import csv as _csv

    from twin.optics.layout import scene_layout
    from twin.scene import save_scene
    from twin.scene.models import Distortion, Scene
    from twin.validate.random_scenes import random_scene

    plain = random_scene(1036)
    lens = plain.lens.model_copy(update={"distortion": Distortion(k1=-8.0)})
    bent = Scene.model_validate(plain.model_copy(update={"lens": lens}).model_dump())
    pin, dist = scene_layout(plain).markers, scene_layout(bent).markers
    shift = [np.hypot(a.u_px - b.u_px, a.v_px - b.v_px) for a, b in zip(pin, dist, strict=True)]
    assert max(shift) > 8.0
    rmse = {}
    for name, sc in (("plain", plain), ("bent", bent)):
        out = tmp_path / name
        assert (
            cli("run", str(save_scene(sc, tmp_path / f"{name}.toml")), "--out", str(out)).code == 0
        )
        summary = json.loads((out / "summary.json").read_text())
        assert all(m["flagged"] == 0 for m in summary["markers"])
        rmse[name] = np.array([m["rmse_mm"] for m in summary["markers"]])
        if name == "bent":
            rows = [r for r in _csv.DictReader((out / "tracks.csv").open()) if r["frame"] == "0"]
            for m in dist:
                u = float(
                    next(
                        r["position_px"]
                        for r in rows
                        if r["marker"] == str(m.id) and r["axis"] == "lateral"
                    )
                )
                v = float(
                    next(
                        r["position_px"]
                        for r in rows
                        if r["marker"] == str(m.id) and r["axis"] == "vertical"
                    )
                )
                assert np.hypot(u - m.u_px, v - m.v_px) < 0.1, (m.id, u - m.u_px, v - m.v_px)
    assert np.all(rmse["bent"] < 1.5 * rmse["plain"]), (rmse["bent"] / rmse["plain"]).round(2)
