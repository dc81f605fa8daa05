"""DIC that flags instead of guessing, and finds large motion: a row of identical printed
dots jumping by up to 100 px per frame (the spacing is 160 px) — no sample that is not
flagged lies on a neighbouring dot (was: 60 of 240 samples silently one spacing off); a
speckle grid jumping 25 and 50 px in one frame — found, none wrong (was: 44 % valid); the
neighbour test against a strain field and a planted false match. Images drawn
supersampled, independent of the tracker's interpolation (issue 29)."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import TwinError
from twin.tracking.centroid import AMBIGUOUS, INCONSISTENT
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.facets import Facet, grid_neighbours, median_outliers
from twin.tracking.rois import Roi
from twin.tracking.zncc_search import nearest_px, rival_offsets

SPACING_PX, RADIUS_PX, SS = 160.0, 14.0, 8


def _dots(xs: np.ndarray, y: float, w: int = 1100, h: int = 120) -> np.ndarray:
    """Dark discs on white, each pixel the mean of SS × SS samples (pixel integration)."""
    yy, xx = (np.mgrid[0 : h * SS, 0 : w * SS] + 0.5) / SS
    img = np.full((h * SS, w * SS), 220.0)
    for x in xs:
        img[(xx - x) ** 2 + (yy - y) ** 2 < RADIUS_PX**2] = 30.0
    return img.reshape(h, SS, w, SS).mean(axis=(1, 3)).round().astype(np.uint8)


@pytest.fixture(scope="module")
def row():
    rng = np.random.default_rng(7)
    base = 150.0 + SPACING_PX * np.arange(6)
    offsets = rng.uniform(-100.0, 100.0, 40)
    offsets[0] = 0.0
    offsets[1:6] = [3.0, -4.0, 2.5, 6.0, 1.0]  # small motion first: tracked, not flagged
    frames = [(k, _dots(base + d, 60.3)) for k, d in enumerate(offsets)]
    return base, offsets, frames


def test_the_spacing_of_look_alikes_is_measured(row):
    base, _, frames = row
    img = frames[0][1].astype(np.float32)
    c = int(base[2])
    tpl = img[60 - 40 : 60 + 41, c - 40 : c + 41]
    # the nearest place where the neighbour's correlation peak rises above 0.8 again
    assert SPACING_PX - 8 <= nearest_px(rival_offsets(img, tpl, c, 60, 200, 0.8)) <= SPACING_PX
    speckle = np.random.default_rng(0).random((200, 200)).astype(np.float32)
    assert nearest_px(rival_offsets(speckle, speckle[80:121, 80:121], 100, 100, 60, 0.8)) == np.inf


@pytest.mark.parametrize("reference", ["first", "incremental"])
def test_no_silent_sample_on_a_neighbouring_dot(row, reference):
    base, offsets, frames = row
    rois = [Roi(i, int(x) - 40, 20, 80, 80) for i, x in enumerate(base)]
    tr = track_dic(iter(frames), rois, options=DicOptions(reference=reference))
    err = (tr.x_px - tr.x_px[0]) - offsets[:, None]  # displacements from the first frame
    valid = np.isfinite(tr.x_px)
    assert not (valid & (np.abs(err) > 2.0)).any()  # no unflagged sample off by > 2 px
    assert valid[:6].all()  # the small motion is measured
    assert np.abs(err[:6]).max() < 0.05
    assert (tr.flags & AMBIGUOUS).any()  # the large jumps are flagged ambiguous
    print(f"{reference}: {valid.mean():.0%} valid, none wrong")


def _speckle_frames(jumps):
    """Speckle moved by whole pixels on a 2× finer grid, then box-averaged: each frame an
    exact half-pixel-step shift, not the tracker's interpolation."""
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(3)
    big = gaussian_filter(rng.random((1000, 1000)), 3)
    big = (big - big.min()) / np.ptp(big)
    out = []
    for k, (dx, dy) in enumerate(jumps):
        sx, sy = round(dx * 2), round(dy * 2)
        crop = big[100 - sy : 900 - sy, 100 - sx : 900 - sx]
        frame = 20 + 200 * crop.reshape(400, 2, 400, 2).mean(axis=(1, 3))
        out.append((k, frame.astype(np.uint8)))
    return out


@pytest.mark.parametrize("reference", ["first", "incremental"])
def test_speckle_jumps_of_25_and_50_px_in_one_frame(reference):
    """A 676-subset grid (21 px subsets, 10 px apart) with jumps far beyond its ±10 px
    search: the ROI found as one template restarts the subsets that lost it."""
    jumps = [(0, 0), (0, 0), (25, 0), (25, 0), (25, -50), (25, -50), (0, 0)]
    opt = DicOptions(reference=reference, step_px=10, subset_px=21)
    tr = track_dic(iter(_speckle_frames(jumps)), [Roi(1, 60, 60, 280, 280)], options=opt)
    true = np.array(jumps, float)
    du = tr.x_px - tr.x_px[0] - true[:, :1]
    dv = tr.y_px - tr.y_px[0] - true[:, 1:]
    valid = np.isfinite(du) & np.isfinite(dv)
    assert tr.x_px.shape[1] == 676 and valid.mean() >= 0.95
    assert not (valid & (np.hypot(du, dv) > 0.5)).any()  # none wrong
    print(f"{reference}: {valid.mean():.2%} valid")


def test_a_grid_is_led_through_a_jump_by_its_reliable_subsets():
    """Reliability-guided propagation (Pan 2009) on its own (the ROI-as-one-template
    restart off): the 676-subset grid through the 25 / 50 px jumps. Each subset measured
    from its own last displacement finds the 25 px jumps in 43.6 % of samples (a few
    through the coarse-to-fine search, none wrong); guided, every subset of a frame whose
    first subset finds the jump follows it (71.3 %: 99.3–100 % in the five frames it
    reaches, none in the two of the 50 px jump, beyond every search), still none wrong;
    with the restart, both 99.98 % (guided 18 % faster)."""
    jumps = [(0, 0), (0, 0), (25, 0), (25, 0), (25, -50), (25, -50), (0, 0)]
    frames = _speckle_frames(jumps)
    true = np.array(jumps, float)
    found = {}
    for guided in (False, True):
        opt = DicOptions(step_px=10, subset_px=21, guided=guided, group_start=False)
        tr = track_dic(iter(frames), [Roi(1, 60, 60, 280, 280)], options=opt)
        du = tr.x_px - tr.x_px[0] - true[:, :1]
        dv = tr.y_px - tr.y_px[0] - true[:, 1:]
        valid = np.isfinite(du) & np.isfinite(dv)
        assert not (valid & (np.hypot(du, dv) > 0.5)).any()  # none wrong
        found[guided] = valid.mean(axis=1)
    assert found[False].mean() < 0.5
    assert (found[True][[0, 1, 2, 3, 6]] >= 0.99).all()  # every frame the pyramid reaches
    assert found[True][[4, 5]].max() < 0.05


def test_the_neighbour_test_passes_strain_and_flags_a_false_match():
    """A 12 × 12 grid under 2 % strain and a 1.5° rotation: no outlier; one subset
    planted 6 px off (a false match the correlation accepted): flagged, alone."""
    facets = [Facet(k, 10 * (k % 12), 10 * (k // 12), 11) for k in range(144)]
    nb = grid_neighbours(facets, [0] * 144)
    c = np.array([f.centre for f in facets], float)
    a = np.array([[0.02, -0.026], [0.026, 0.02]])  # strain + rotation
    d = (c @ a.T)[None]
    assert not median_outliers(d, nb).any()
    d = d.copy()
    d[0, 77] += (6.0, 0.0)
    assert np.flatnonzero(median_outliers(d, nb)[0]).tolist() == [77]


def test_the_round_trip_flags_false_matches_and_spares_true_ones():
    """484 single-subset ROIs (no grid, so no neighbour test; no ROI restart) through the
    25 / 50 px jumps with the threshold loosened to ZNCC 0.6: silent wrong samples (off by
    > 0.5 px, up to 78 px) 147 without the round trip, 78 with it (measured); on the same
    speckle's sub-pixel steps the round trip flags nothing."""
    jumps = [(0, 0), (0, 0), (25, 0), (25, 0), (25, -50), (25, -50), (0, 0)]
    rois = [Roi(k, 60 + 12 * (k % 22), 60 + 12 * (k // 22), 21, 21) for k in range(484)]
    wrong = {}
    for fb in (False, True):
        opt = DicOptions(group_start=False, forward_backward=fb, min_zncc=0.6)
        tr = track_dic(iter(_speckle_frames(jumps)), rois, options=opt)
        true = np.array(jumps, float)
        err = np.hypot(tr.x_px - tr.x_px[0] - true[:, :1], tr.y_px - tr.y_px[0] - true[:, 1:])
        wrong[fb] = int((np.isfinite(err) & (err > 0.5)).sum())
    assert wrong[False] > 100 and wrong[True] < 0.6 * wrong[False], wrong
    steps = [(0.5 * k, -0.5 * k) for k in range(6)]
    opt = DicOptions(forward_backward=True)
    tr = track_dic(iter(_speckle_frames(steps)), rois[:60], options=opt)
    assert not (tr.flags & INCONSISTENT).any()
    true = np.array(steps, float)
    err = np.hypot(tr.x_px - tr.x_px[0] - true[:, :1], tr.y_px - tr.y_px[0] - true[:, 1:])
    assert np.nanmax(err) < 0.05


def test_a_member_that_leaves_its_declared_rigid_group_is_flagged(tmp_path):
    """Five speckle patches in a row declared one rigid group ("deck", read from the ROI
    file) move together by 0.5 px a frame; in frames 3 and 4 patch 2 moves 6 px more: those
    two samples are flagged ambiguous and the rest stay valid and within 0.05 px of the
    truth. Undeclared, the same samples are measured (the patch did move)."""
    import json

    from scipy.ndimage import gaussian_filter, shift

    from twin.tracking.rois import load_rois

    rng = np.random.default_rng(5)
    texture = gaussian_filter(rng.random((120, 400)), 2.0)
    texture = 20 + 200 * (texture - texture.min()) / np.ptp(texture)
    frames, truth = [], []
    for k in range(7):
        extra = 6.0 if k in (3, 4) else 0.0
        img = shift(texture, (0, 0.5 * k), order=3, mode="nearest")
        moved = shift(texture, (0, 0.5 * k + extra), order=3, mode="nearest")
        img[30:90, 150:210] = moved[30:90, 150:210]  # patch 2's part of the deck
        frames.append((k, img.astype(np.uint8)))
        truth.append([0.5 * k + (extra if j == 2 else 0.0) for j in range(5)])
    rows = [
        {"marker_id": j, "x0": 20 + 65 * j, "y0": 40, "width": 41, "height": 41, "group": "deck"}
        for j in range(5)
    ]
    path = tmp_path / "rois.json"
    path.write_text(json.dumps(rows))
    rois = load_rois(path)
    assert {r.group for r in rois} == {"deck"}
    opt = DicOptions(search_px=10, pyramid_levels=0)
    for declared in (True, False):
        use = rois if declared else [Roi(r.marker_id, r.x0, r.y0, r.width, r.height) for r in rois]
        tr = track_dic(iter(frames), use, options=opt)
        err = tr.x_px - tr.x_px[0] - np.array(truth)
        bad = (tr.flags & AMBIGUOUS) > 0
        if declared:
            assert np.argwhere(bad).tolist() == [[3, 2], [4, 2]]
            assert np.nanmax(np.abs(err)) < 0.05 and np.isfinite(err).sum() == 35 - 2
        else:
            assert not bad.any() and np.nanmax(np.abs(err)) < 0.05
    path.write_text(json.dumps([{**rows[0], "group": 7}]))
    with pytest.raises(TwinError, match=r"\[0\]\.group: 7 is not a name"):
        load_rois(path)


PANEL_PX = 8.0


def _parapet(tx: float, ty: float, amp: np.ndarray, width: np.ndarray) -> np.ndarray:
    """A parapet seen from the side, moved by (tx, ty): bright posts every PANEL_PX along x
    (each its own brightness and width, as weathered panels), a handrail and a curb; each
    pixel the mean of SS × SS samples."""
    h, w = 120, 360
    yy, xx = (np.mgrid[0 : h * SS, 0 : w * SS] + 0.5) / SS
    x, y = xx - tx, yy - ty
    k = np.floor(x / PANEL_PX).astype(int) % len(amp)
    img = np.full(x.shape, 60.0)
    post = ((x / PANEL_PX) % 1.0 < width[k]) & (y > 40) & (y < 80)
    img[post] = (170.0 * amp[k])[post]
    img[(y > 48) & (y < 51)] = 200.0
    img[(y >= 80) & (y < 86)] = 140.0
    return img.reshape(h, SS, w, SS).mean(axis=(1, 3)).round().clip(0, 255).astype(np.uint8)


@pytest.mark.parametrize("reference", ["first", "incremental"])
def test_a_parapet_is_followed_across_and_along_its_panels(reference):
    """Six subsets on a parapet whose panels repeat every 8 px (look-alikes at 6–8 px, frame-0
    ZNCC 0.83–0.97), moved 5 px along it (more than half a panel, 3 frames each way) and
    6 px across it (10 frames, the Tacoma film's roll per real step): a jump is ambiguous
    only where a look-alike would explain it as the smaller motion and that place was not
    searched, or where the look-alike, registered too, matches nearly as well. Measured:
    the five subsets with distinct neighbours valid in 83 (first reference) / 85
    (incremental) of 85 samples (was 15 of 85: every jump beyond half the look-alike
    distance flagged), none off by more than 0.27 px; the one whose neighbour panel
    correlates 0.97 ambiguous in 13 of 17 frames (was 17), the other 4 right."""
    rng = np.random.default_rng(11)
    amp, width = 1 + 0.25 * rng.standard_normal(200), rng.uniform(0.25, 0.5, 200)
    steps = [(0.0, 0.0)] + [(5.0, rng.uniform(-1, 1)) for _ in range(3)]
    steps += [(-5.0, rng.uniform(-1, 1)) for _ in range(3)]
    steps += [(rng.uniform(-1.5, 1.5), -6.0) for _ in range(5)]
    steps += [(rng.uniform(-1.5, 1.5), 6.0) for _ in range(5)]
    pos = np.cumsum(steps, axis=0)
    frames = [(k, _parapet(*p, amp, width)) for k, p in enumerate(pos)]
    rois = [Roi(i, 50 + 45 * i, 45, 21, 21) for i in range(6)]
    tr = track_dic(iter(frames), rois, options=DicOptions(reference=reference))
    err = np.hypot(tr.x_px - tr.x_px[0] - pos[:, :1], tr.y_px - tr.y_px[0] - pos[:, 1:])
    valid = np.isfinite(err)
    assert not (valid & (err > 1.0)).any()  # none on a neighbouring panel
    assert np.nanmax(err) < 0.3
    assert valid[:, :5].mean() >= 0.95
    assert (tr.flags[:, 5] & AMBIGUOUS).astype(bool).sum() >= 12
