"""Subset DIC against motion known exactly: speckle moved by a Fourier (band-limited)
shift — not by any interpolation kernel a tracker uses — quantised to 8 bits with 1 DN of
noise (the DIC Challenge's way of reporting bias and noise against shift)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy import ndimage

from twin.render.frames import fourier_shift
from twin.tracking.centroid import AMBIGUOUS, ILL_CONDITIONED
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.rois import Roi

N = 256


@pytest.fixture(scope="module")
def speckle():
    rng = np.random.default_rng(0)
    base = ndimage.gaussian_filter(rng.standard_normal((N, N)), 2.0)
    return (base - base.min()) / (base.max() - base.min())


def _frames(pattern, shifts, seed=1):
    rng = np.random.default_rng(seed)
    out = []
    for k, (dx, dy) in enumerate(shifts):
        moved = fourier_shift(pattern, dx, dy)
        img = np.clip(np.rint(20 + 200 * moved + rng.standard_normal(moved.shape)), 0, 255)
        out.append((k, img.astype(np.uint8)))
    return out


def _roi(size=31):
    c = N // 2
    return Roi(1, c - size // 2, c - size // 2, size, size)


def test_subpixel_ramp_is_unbiased(speckle):
    shifts = [(s, -0.6 * s) for s in np.linspace(0.0, 2.0, 41)]
    tr = track_dic(_frames(speckle, shifts), [_roi()], options=DicOptions(subset_px=31))
    u = tr.x_px[:, 0] - tr.x_px[0, 0]
    v = tr.y_px[:, 0] - tr.y_px[0, 0]
    true_u = np.array([s[0] for s in shifts])
    true_v = np.array([s[1] for s in shifts])
    assert (tr.flags == 0).all()
    assert abs(np.polyfit(true_u, u, 1)[0] - 1) <= 0.005
    assert abs(np.polyfit(true_v, v, 1)[0] - 1) <= 0.005
    assert np.sqrt(np.mean((u - true_u) ** 2)) <= 0.02
    assert np.sqrt(np.mean((v - true_v) ** 2)) <= 0.02


def test_systematic_error_against_subpixel_shift(speckle):
    """The bias at 0, 0.1 … 1 px (five noise draws each) stays below 0.01 px: no
    interpolation S-curve (cv2.INTER_CUBIC in the old refinement left one)."""
    for s in np.arange(0.0, 1.01, 0.1):
        tr = track_dic(
            _frames(speckle, [(0.0, 0.0)] + [(s, 0.0)] * 5, seed=int(10 * s)),
            [_roi()],
            options=DicOptions(subset_px=31),
        )
        err = tr.x_px[1:, 0] - tr.x_px[0, 0] - s
        assert abs(err.mean()) < 0.01, (s, err.mean())


def test_large_motion_is_followed(speckle):
    """A ±25 px sinusoid (2.6 px per frame at most): the search follows the previous
    displacement, so a ±10 px window never limits the motion."""
    t = np.arange(120)
    shifts = [(25 * np.sin(2 * np.pi * k / 60), 10 * np.cos(2 * np.pi * k / 45)) for k in t]
    tr = track_dic(_frames(speckle, shifts), [_roi()], options=DicOptions(subset_px=31))
    u = tr.x_px[:, 0] - tr.x_px[0, 0]
    v = tr.y_px[:, 0] - tr.y_px[0, 0] + 10.0  # frame 0 is at dy = 10
    ok = np.isfinite(u) & np.isfinite(v)
    assert ok.mean() >= 0.98
    assert np.sqrt(np.mean((u[ok] - [s[0] for s in np.array(shifts)[ok]]) ** 2)) <= 0.05
    assert np.sqrt(np.mean((v[ok] - [s[1] for s in np.array(shifts)[ok]]) ** 2)) <= 0.05


def _blobs_frame(theta: float, tx: float, ty: float, rng, size: int = 80) -> np.ndarray:
    """Gaussian blobs (σ = 2 px) rotated by ``theta`` about the frame's centre and moved by
    (tx, ty), evaluated exactly at the pixel centres (no resampling), 8 bits, 1 DN noise."""
    pts = np.random.default_rng(7).uniform(-30, size + 30, (700, 2))
    c = size / 2
    ct, st = np.cos(theta), np.sin(theta)
    px = c + ct * (pts[:, 0] - c) - st * (pts[:, 1] - c) + tx
    py = c + st * (pts[:, 0] - c) + ct * (pts[:, 1] - c) + ty
    keep = (px > -8) & (px < size + 8) & (py > -8) & (py < size + 8)
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    img = np.exp(-((xx[..., None] - px[keep]) ** 2 + (yy[..., None] - py[keep]) ** 2) / 8.0).sum(
        axis=-1
    )
    noisy = 20 + 60 * img + rng.standard_normal(img.shape)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("reference", ["first", "incremental"])
def test_a_rotating_subset_is_followed_without_drift(reference):
    """40° of rotation over 60 frames plus a few px of motion: the affine warp carried
    from frame to frame and a search template deformed by it keep the subset (an
    undeformed template lost it past ~20°); the incremental reference, renewed whenever
    the warp's gradients pass 0.1, keeps the same material point (a reference centred on
    a whole pixel sits up to 0.5 px off it) — no drift."""
    rng = np.random.default_rng(3)
    k = np.arange(60)
    theta = np.radians(40.0) * k / 59
    tx, ty = 5 * np.sin(2 * np.pi * k / 30), 3 * np.sin(2 * np.pi * k / 23)
    frames = [(i, _blobs_frame(theta[i], tx[i], ty[i], rng)) for i in k]
    tr = track_dic(frames, [Roi(0, 25, 25, 31, 31)], options=DicOptions(reference=reference))
    err = np.hypot(tr.x_px[:, 0] - tr.x_px[0, 0] - tx, tr.y_px[:, 0] - tr.y_px[0, 0] - ty)
    assert (tr.flags == 0).all()
    assert np.sqrt(np.mean(err**2)) <= 0.01 and err[-10:].mean() <= 0.015


def test_an_incremental_reference_renewed_every_frame_keeps_the_point(speckle):
    """A new reference at every frame (update_below ≈ 1): each is centred on a whole pixel,
    the tracked point's sub-pixel offset from it carried along (before, every renewal
    jumped by that offset, up to 0.5 px)."""
    shifts = [(0.37 * s, -0.23 * s) for s in range(30)]
    opts = DicOptions(subset_px=31, reference="incremental", update_below=0.999999)
    tr = track_dic(_frames(speckle, shifts), [_roi()], options=opts)
    u = tr.x_px[:, 0] - tr.x_px[0, 0]
    v = tr.y_px[:, 0] - tr.y_px[0, 0]
    err = np.hypot(u - [s[0] for s in shifts], v - [s[1] for s in shifts])
    assert (tr.flags == 0).all() and err.max() <= 0.05, err.max()


def test_motion_beyond_the_search_window_is_found_coarse_to_fine(speckle):
    """Up to 12.6 px between frames with a ±6 px search: without the pyramid (and without
    the ROI-level start) the subset is lost in the first fast frame (search_edge, then
    low_correlation: 3 % valid); with two halvings (±24 px) it is followed."""
    k = np.arange(60)
    shifts = [(40 * np.sin(2 * np.pi * i / 20), 15 * np.cos(2 * np.pi * i / 25)) for i in k]
    frames = _frames(speckle, shifts)
    flat_opt = DicOptions(search_px=6, pyramid_levels=0, group_start=False)
    flat = track_dic(frames, [_roi()], options=flat_opt)
    assert np.isfinite(flat.x_px[:, 0]).mean() <= 0.1
    tr = track_dic(frames, [_roi()], options=DicOptions(search_px=6, group_start=False))
    u = tr.x_px[:, 0] - tr.x_px[0, 0]
    v = tr.y_px[:, 0] - tr.y_px[0, 0] + 15.0
    ok = np.isfinite(u) & np.isfinite(v)
    true = np.array(shifts)
    assert ok.mean() >= 0.95
    assert np.sqrt(np.mean((u[ok] - true[ok, 0]) ** 2)) <= 0.02
    assert np.sqrt(np.mean((v[ok] - true[ok, 1]) ** 2)) <= 0.02


def test_an_edge_reports_the_axis_along_it_as_unobservable():
    img = np.zeros((120, 120))
    img[:, 60:] = 200.0
    img = ndimage.gaussian_filter(img, 1.5)
    frames = [
        (k, np.clip(fourier_shift(img, 0.0, 0.0) + 20, 0, 255).astype(np.uint8)) for k in range(3)
    ]
    moved = np.clip(fourier_shift(img, 0.4, 3.0) + 20, 0, 255).astype(np.uint8)
    frames.append((3, moved))
    tr = track_dic(frames, [Roi(1, 45, 45, 31, 31)], options=DicOptions(subset_px=31))
    assert (tr.flags == ILL_CONDITIONED).all()
    assert np.isnan(tr.y_px).all()  # along the (vertical) edge: unobservable, not "motion"
    assert tr.x_px[3, 0] - tr.x_px[0, 0] == pytest.approx(0.4, abs=0.03)


def _edge_gains(sigma_px: float, prefilter_px: float) -> tuple[list, list]:
    """Gain (regression slope on the truth) of DIC and of OpenCV's Lucas–Kanade for a
    sharp edge oscillating by ±0.1 px, at ten sub-pixel phases of the edge."""
    from edge_model import edge_image

    from twin.tracking.dic import dic_displacements
    from twin.tracking.facets import Facet

    rng = np.random.default_rng(0)
    truth = 0.1 * np.sin(0.7 * np.arange(80))
    p0 = np.array([[[30, 20]]], np.float32)
    dic, lk = [], []
    for phase in np.arange(0.0, 1.0, 0.1):
        frames = [
            np.clip(
                np.rint(edge_image(20 + phase + d, sigma_px) + rng.normal(0, 0.5, (40, 60))), 0, 255
            ).astype(np.uint8)
            for d in truth
        ]
        opts = DicOptions(search_px=3, prefilter_sigma_px=prefilter_px)
        d, _, _ = dic_displacements(frames[0], frames, [Facet(0, 25, 15, 11)], options=opts)
        lk_v = [
            cv2.calcOpticalFlowPyrLK(
                frames[0], f, p0, None, winSize=(11, 11), maxLevel=0, minEigThreshold=1e-9
            )[0][0, 0, 1]
            - 20
            for f in frames
        ]
        dic.append(np.polyfit(truth - truth[0], d[:, 0, 1], 1)[0])
        lk.append(np.polyfit(truth - truth[0], lk_v, 1)[0])
    return dic, lk


def test_a_sharp_edge_is_read_without_interpolation_bias():
    """A step blurred to σ = 0.53 px (the Photron beam's edges, fitted) and integrated by
    square pixels is not band-limited: without a pre-filter the spline's gain depends on
    the edge's sub-pixel phase (measured 0.95–1.06), OpenCV's Lucas–Kanade reads it 10–12 %
    high at every phase; the σ = 1 px Gaussian pre-filter (the default) makes DIC's gain
    0.998–1.009."""
    dic, lk = _edge_gains(0.53, 1.0)
    assert max(abs(g - 1) for g in dic) <= 0.012, dic
    assert min(lk) >= 1.08, lk  # the bias the beam test's comparison with LK has to allow
    raw, _ = _edge_gains(0.53, 0.0)
    assert max(raw) - min(raw) >= 0.06, raw  # the phase-dependent gain the filter removes


def test_periodic_stripes_are_ambiguous():
    x = np.arange(160)
    stripes = 110 + 90 * np.sin(2 * np.pi * x / 7.0)
    rng = np.random.default_rng(0)
    img = (
        np.tile(stripes, (160, 1))
        + ndimage.gaussian_filter(rng.standard_normal((160, 160)), 3) * 30
    )
    frames = [(k, np.clip(img, 0, 255).astype(np.uint8)) for k in range(2)]
    tr = track_dic(frames, [Roi(1, 65, 65, 31, 31)], options=DicOptions(subset_px=31))
    assert (tr.flags & AMBIGUOUS).all()
    assert np.isnan(tr.x_px).all()


def test_options_are_checked():
    from twin.errors import TwinError

    for bad, word in (
        (DicOptions(subset_px=10), "--subset-px"),
        (DicOptions(search_px=0), "--search-px"),
        (DicOptions(reference="last"), "--reference"),
        (DicOptions(min_zncc=1.5), "--min-zncc"),
        (DicOptions(prefilter_sigma_px=-1), "--prefilter-px"),
    ):
        with pytest.raises(TwinError, match=word):
            bad.check()


def test_roi_file_sets_subset_and_search_per_roi(tmp_path, speckle):
    import json

    from twin.errors import TwinError
    from twin.tracking.facets import roi_facet
    from twin.tracking.rois import load_rois

    path = tmp_path / "rois.json"
    path.write_text(
        json.dumps(
            [
                {
                    "marker_id": 1,
                    "x0": 100,
                    "y0": 100,
                    "width": 41,
                    "height": 41,
                    "subset_px": 21,
                    "search_px": 4,
                },
                {"marker_id": 2, "x0": 10, "y0": 10, "width": 30, "height": 40, "step_px": 7},
            ]
        )
    )
    a, b = load_rois(path)
    fa, fb = roi_facet(a, None), roi_facet(b, 15)
    assert (fa.size, fa.search_px, fa.centre) == (21, 4, (120, 120))
    assert (fb.size, fb.search_px, b.step_px) == (15, None, 7)
    assert roi_facet(b, None).size == 29  # the shorter side, made odd
    path.write_text(
        json.dumps([{"marker_id": 1, "x0": 0, "y0": 0, "width": 9, "height": 9, "subset": 7}])
    )
    with pytest.raises(TwinError, match=r"\[0\]\.subset: unknown key"):
        load_rois(path)
    path.write_text(
        json.dumps([{"marker_id": 1, "x0": 0, "y0": 0, "width": 9, "height": 9, "subset_px": 8}])
    )
    with pytest.raises(TwinError, match=r"\[0\]\.subset_px: must be odd"):
        load_rois(path)


def test_numpy_path_gives_the_compiled_answer(speckle, monkeypatch):
    """Without Numba the same IC-GN runs in NumPy (scipy's map_coordinates for the spline)."""
    import twin.tracking.icgn as icgn

    frames = _frames(speckle, [(0.0, 0.0), (0.37, -1.21), (1.6, 0.4)])
    compiled = track_dic(frames, [_roi()], options=DicOptions(subset_px=31))
    monkeypatch.setattr(icgn, "_bspline_kernel", lambda: None)
    plain = track_dic(frames, [_roi()], options=DicOptions(subset_px=31))
    np.testing.assert_allclose(plain.x_px, compiled.x_px, atol=2e-3)
    np.testing.assert_allclose(plain.y_px, compiled.y_px, atol=2e-3)


def test_a_step_fills_the_roi_with_a_grid_of_subsets(speckle, tmp_path):
    """--step: subsets 20 px apart, centred in the ROI and inside it, ids ROI·1000 + k;
    each follows the speckle's shift."""
    from twin.errors import TwinError
    from twin.tracking.facets import roi_facets

    roi = Roi(3, 10, 20, 100, 50, subset_px=11)
    grid = roi_facets(roi, None, 20)
    assert [f.marker_id for f in grid] == list(range(3000, 3010))
    assert sorted({f.centre[0] for f in grid}) == [19, 39, 59, 79, 99]
    assert sorted({f.centre[1] for f in grid}) == [34, 54]
    assert min(f.x0 for f in grid) >= 10 and max(f.x0 + f.size for f in grid) <= 110
    assert roi_facets(roi, None, None)[0].centre == (59, 44)  # no step: one, at the centre
    with pytest.raises(TwinError, match="ROI 3: a 61 px subset does not fit its 50 px"):
        roi_facets(Roi(3, 10, 20, 100, 50, subset_px=61), None, 20)
    frames = _frames(speckle, [(0.0, 0.0), (0.4, -0.7)])
    tr = track_dic(frames, [Roi(1, 90, 90, 60, 40)], options=DicOptions(subset_px=21, step_px=15))
    assert len(tr.marker_ids) == 3 * 2 and (tr.flags == 0).all()
    np.testing.assert_allclose(tr.x_px[1] - tr.x_px[0], 0.4, atol=0.02)
    np.testing.assert_allclose(tr.y_px[1] - tr.y_px[0], -0.7, atol=0.02)


def test_whole_frame_splines_give_the_windowed_answer(speckle, monkeypatch):
    """Many subsets in a small frame sample one B-spline fit of the whole frame
    (icgn.frame_splines) instead of one window per registration step: the same answers
    (to 1e-3 px), RMS 0.02 px from the Fourier-shifted truth (1 DN noise); the whole-frame fit is
    used only for the very frame it was made from."""
    import twin.tracking.dic as dic
    import twin.tracking.icgn as icgn

    shifts = [(0.0, 0.0), (0.37, -1.21), (1.6, 0.4), (-2.3, 2.7)]
    frames = _frames(speckle, shifts)
    rois = [Roi(1, 60, 60, 130, 130, subset_px=21, step_px=26)]
    calls = []
    real = icgn._WholeFrame.coefficients
    monkeypatch.setattr(icgn._WholeFrame, "coefficients", lambda s: calls.append(1) or real(s))
    whole = track_dic(frames, rois, options=DicOptions())
    assert len(whole.marker_ids) == 25 and 0 < len(calls)
    monkeypatch.setattr(dic, "WHOLE_FRAME_PX_PER_SUBSET", 0)  # every frame by windows
    n_whole = len(calls)
    windowed = track_dic(frames, rois, options=DicOptions())
    assert len(calls) == n_whole and (whole.flags == 0).all() and (windowed.flags == 0).all()
    np.testing.assert_allclose(whole.x_px, windowed.x_px, atol=1e-3)
    np.testing.assert_allclose(whole.y_px, windowed.y_px, atol=1e-3)
    true = np.array(shifts)
    err = np.hypot(
        whole.x_px - whole.x_px[0] - true[:, :1], whole.y_px - whole.y_px[0] - true[:, 1:]
    )
    assert np.sqrt(np.mean(err**2)) <= 0.02 and err.max() <= 0.05
    other = frames[1][1].copy()  # a different array inside the block: windows as before
    sub = icgn.reference_subset(frames[0][1], 128, 128, 10, 1.0)
    with icgn.frame_splines(frames[1][1], 1.0):
        inside = icgn.register(other, sub, (0.0, -1.0))
    assert len(calls) == n_whole and abs(inside.u - 0.37) < 0.02 and abs(inside.v + 1.21) < 0.02
