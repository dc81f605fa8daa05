"""Black borders around the picture (a scanned film, a letterbox): found, and DIC measures
inside them — a subset holding a border's static edge follows neither it nor the scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from twin.render.frames import fourier_shift
from twin.tracking.borders import describe_borders, picture_box
from twin.tracking.centroid import LOST
from twin.tracking.dic import DicOptions, dic_displacements, track_dic
from twin.tracking.facets import Facet
from twin.tracking.rois import Roi
from twin.tracking.sources import iter_frames

FILM = Path(__file__).resolve().parent / "data" / "realdata" / "tacoma_bridge.mp4"
BAR = 16  # rows of black above and below the picture


def _letterboxed(shifts: list[tuple[float, float]]) -> list[tuple[int, np.ndarray]]:
    """Speckle (Fourier-shifted: no interpolation kernel the tracker shares) moving behind a
    static letterbox: 16 black rows at the top and the bottom of a 160 × 200 frame."""
    rng = np.random.default_rng(4)
    base = ndimage.gaussian_filter(rng.standard_normal((160, 200)), 2.0)
    base = (base - base.min()) / (base.max() - base.min())
    frames = []
    for k, (dx, dy) in enumerate(shifts):
        img = np.rint(30 + 190 * fourier_shift(base, dx, dy) + rng.standard_normal(base.shape))
        img[:BAR], img[-BAR:] = 2.0, 2.0
        frames.append((k, np.clip(img, 0, 255).astype(np.uint8)))
    return frames


def test_the_tacoma_films_black_rows_are_found():
    picture = next(iter(iter_frames(FILM)))[1]
    box = picture_box(picture)
    assert box == (15, 235, 0, 334)  # rows 0–12 and 237–249 black, 2 rows of blur beside
    assert describe_borders(box, picture.shape) == "rows 0–14 and 235–249"


def test_a_subset_on_the_letterbox_edge_is_lost_not_held_by_it():
    shifts = [(0.3 * k, -0.5 * k) for k in range(10)]  # the picture moves up 4.5 px
    frames = _letterboxed(shifts)
    assert picture_box(frames[0][1]) == (BAR + 2, 160 - BAR - 2, 0, 200)
    edge = Roi(1, 90, 160 - BAR - 21 + 10, 21, 21)  # 10 of its rows in the bottom border
    inner = Roi(2, 90, 70, 21, 21)
    tr = track_dic(frames, [edge, inner], options=DicOptions(reference="incremental"))
    assert (tr.flags[:, 0] == LOST).all() and np.isnan(tr.y_px[:, 0]).all()
    true = np.array(shifts)
    assert (tr.flags[:, 1] == 0).all()
    np.testing.assert_allclose(tr.x_px[:, 1] - tr.x_px[0, 1], true[:, 0], atol=0.05)
    np.testing.assert_allclose(tr.y_px[:, 1] - tr.y_px[0, 1], true[:, 1], atol=0.05)
    # measured on the whole frame, the static edge holds the subset's vertical motion:
    # accepted samples 2.6 px off (with 2 rows in the border 0.8 px, every one accepted)
    f = Facet(1, edge.x0, edge.y0, 21)
    opt = DicOptions(reference="incremental")
    d, _, flags = dic_displacements(frames[0][1], [im for _, im in frames], [f], options=opt)
    ok = flags[:, 0] == 0
    assert ok.sum() >= 5 and np.abs(d[ok, 0, 1] - true[ok, 1]).max() > 2.0


def test_a_dark_part_of_the_scene_is_no_border():
    img = np.full((120, 240), 180, np.uint8)
    img[:, :60] = 5  # dark on one side only: the scene's own
    assert picture_box(img) == (0, 120, 0, 240)
    img[:, -20:] = 5  # dark on both sides, 60 and 20 columns: not a pillarbox
    assert picture_box(img) == (0, 120, 0, 240)
    img[:, -58:] = 5  # 60 and 58: a pillarbox, with 2 columns of blur beside each
    assert picture_box(img) == (0, 120, 62, 180)
    assert describe_borders((0, 120, 62, 180), img.shape) == "columns 0–61 and 180–239"
    assert picture_box(np.zeros((50, 50), np.uint8)) == (0, 50, 0, 50)  # black throughout


def test_track_says_where_the_borders_are(cli, tmp_path):
    """``twin track --method dic`` on PNG frames of the letterbox: the borders named, the
    subset on them lost, the one inside valid in every frame."""
    import csv
    import json

    import cv2

    folder = tmp_path / "frames"
    folder.mkdir()
    for k, img in _letterboxed([(0.3 * k, -0.5 * k) for k in range(6)]):
        cv2.imwrite(str(folder / f"f{k:03d}.png"), img)
    rois = [{"marker_id": 1, "x0": 90, "y0": 133, "width": 21, "height": 21},
            {"marker_id": 2, "x0": 90, "y0": 70, "width": 21, "height": 21}]  # fmt: skip
    (tmp_path / "rois.json").write_text(json.dumps(rois))
    out = tmp_path / "t.csv"
    res = cli("track", str(folder), "--rois", str(tmp_path / "rois.json"), "--method", "dic",
              "--out", str(out))  # fmt: skip
    assert res.code == 0, res.err
    assert "black borders around the picture (rows 0–17 and 142–159)" in res.out
    assert "marker 1 0 % (lost)" in res.out
    rows = list(csv.DictReader(out.open()))
    assert all(r["flags"] == "" for r in rows if r["marker"] == "2")
    assert all(r["flags"] == "lost" for r in rows if r["marker"] == "1")
