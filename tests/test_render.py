"""Rendering: the camera and marker images against the optics, the fast path against full
renders, photometry, the sensor and determinism. Renders are small crops at modest spp."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from twin.backend import load_mitsuba
from twin.data import fig_3_12_peaks
from twin.optics.dof import blur_diameter, image_scale
from twin.optics.layout import scene_layout
from twin.optics.psf import binarised_diameter
from twin.optics.view import camera_model
from twin.render.appearance import (
    photometric_factor,
    render_appearances,
    render_crop,
    virtual_position,
)
from twin.render.frames import FrameRenderer, camera_at
from twin.render.mitsuba_scene import CropSpec
from twin.render.sensor_model import SensorResponse
from twin.scene import load_scene
from twin.structure.simulate import simulate
from twin.tracking.centroid import weighted_centroid

PITCH = 5.5e-6


@pytest.fixture(scope="module")
def mi():
    return load_mitsuba("llvm_ad_mono")


def single_marker_scene(distance_m: float, kind: str, scale_model: str = "pinhole"):
    """The cc_truss camera with one marker on the optical axis at ``distance_m``."""
    sc = load_scene("cc_truss")
    cam = np.array(sc.camera.position_m)
    axis = np.array(sc.camera.look_at_m) - cam
    pos = cam + axis / np.linalg.norm(axis) * distance_m
    mk = sc.markers[4].model_copy(
        update={"kind": kind, "attach_m": tuple(pos), "jig_offset_m": (0.0, 0.0, 0.0)}
    )
    lens = sc.lens.model_copy(update={"scale_model": scale_model})
    return sc.model_copy(
        update={
            "markers": (mk,),
            "lens": lens,
            "mirrors": (),
            "illumination": sc.illumination.model_copy(update={"beam_splitter": None}),
        }
    )


def crop_around(uv, size):
    return CropSpec(round(uv[0]) - size // 2, round(uv[1]) - size // 2, size, size)


def centroid(img, crop):
    """Intensity-weighted centroid in full-sensor pixels."""
    x, y = weighted_centroid(img)
    return np.array([x + crop.u0, y + crop.v0])


@pytest.mark.parametrize("kind", ["led", "corner_cube"])
def test_apparent_diameter_matches_the_thin_lens_at_the_threshold(mi, kind):
    errors, eq_3_5 = {}, {}
    for d in (7.3, 9.3, 11.3):
        sc = single_marker_scene(d, kind)
        mk = sc.markers[0]
        uv = camera_model(sc).project(mk.position_m)
        crop = crop_around(uv, 136)
        img = render_crop(mi, sc, mk, mk.position_m, crop, spp=128, seed=1)
        plateau = np.median(img[img > 0.5 * img.max()])
        measured = 2 / np.sqrt(np.pi) * np.sqrt((img > 0.08 * plateau).sum())  # Eq. (3.8)
        a = float(image_scale(d, 0.41, 9.3)) * mk.diameter_m / PITCH / 2
        b = float(blur_diameter(d, 0.41, 32, 9.3)) / PITCH / 2
        errors[d] = measured - binarised_diameter(a, b, 0.08)
        eq_3_5[d] = 2 * (a + b), measured
    assert max(abs(e) for e in errors.values()) < 1.0, errors
    for d in (7.3, 11.3):  # blurred: Eq. 3.5 counts the whole blur skirt, θ cuts it
        assert eq_3_5[d][1] < eq_3_5[d][0] - 1.0, eq_3_5
    assert eq_3_5[9.3][1] == pytest.approx(eq_3_5[9.3][0], abs=1.0)  # in focus: b = 0


#: Seeds of a statistical render check, and the two-sided confidence it is stated at.
SEEDS = (11, 12, 13, 14)
T_999_3 = 12.924  # Student's t, 99.9 % two-sided, 3 degrees of freedom


@pytest.mark.parametrize("scale_model", ["pinhole", "thin_lens"])
def test_ten_millimetre_jig_gives_the_scaling_factor(mi, scale_model):
    """§2.4.3.1 / §3.3.3: a 10 mm vertical stage motion, rendered, gives the scaling factor
    of the camera model: with 99.9 % confidence (four seeds, Student's t on their spread)
    the rendered factor lies within 0.5 % of it."""
    for d in (7.3, 11.3):
        sc = single_marker_scene(d, "corner_cube", scale_model)
        mk = sc.markers[0]
        cam = camera_model(sc)
        expected = 1e-3 * scene_layout(sc).markers[0].sf_vertical_projection_mm_per_px
        factors = []
        for seed in SEEDS:
            pos = []
            for dy in (0.0, 0.010):
                p = mk.position_m + np.array([0.0, dy, 0.0])
                crop = crop_around(cam.project(p), 128)
                img = render_crop(mi, sc, mk, p, crop, spp=32, seed=seed)
                pos.append(centroid(img, crop))
            factors.append(0.010 / np.linalg.norm(pos[1] - pos[0]))
        mean = float(np.mean(factors))
        half = T_999_3 * float(np.std(factors, ddof=1)) / np.sqrt(len(SEEDS))
        assert abs(mean - expected) + half < 5e-3 * expected, (d, mean, half, expected)


@pytest.fixture(scope="module")
def moving_pair():
    """The dual-side scene reduced to markers 4 (direct) and 13 (through both mirrors)."""
    sc = load_scene("dual_side_truss")
    sc = sc.model_copy(update={"markers": (sc.markers[4], sc.markers[13])})
    gt, _, _ = simulate(sc)
    return sc, gt


def test_fast_path_matches_full_renders(mi, moving_pair):
    sc, gt = moving_pair
    apps = render_appearances(mi, sc, spp=256, seed=3)
    fr = FrameRenderer(sc, apps, seed=3)
    ru, rv, _, _ = sc.sensor.roi_box
    diffs = []
    for k in (123, 126, 131):  # just after the tap at 0.5 s: fast motion, motion blur
        fast, full = fr.radiance_fast(gt, k), fr.radiance_full(mi, gt, k, spp=384)
        for app in apps:
            box = (
                slice(app.crop.v0 - rv, app.crop.v0 - rv + app.crop.height),
                slice(app.crop.u0 - ru, app.crop.u0 - ru + app.crop.width),
            )
            diffs.append(centroid(fast[box], app.crop) - centroid(full[box], app.crop))
    moved = np.abs(gt.marker_displacement_m[[123, 126, 131]]).max()
    assert moved > 1e-4  # the check set really moves (> 0.1 mm)
    rms = float(np.sqrt(np.mean(np.square(diffs))))
    assert rms < 0.02, rms


def test_same_seed_same_frames(mi, moving_pair):
    sc, gt = moving_pair
    apps = render_appearances(mi, sc, spp=16, seed=5)
    again = render_appearances(mi, sc, spp=16, seed=5)
    assert all(np.array_equal(a.image, b.image) for a, b in zip(apps, again, strict=True))
    f1 = FrameRenderer(sc, apps, seed=5).frame_fast(gt, 130)
    f2 = FrameRenderer(sc, again, seed=5).frame_fast(gt, 130)
    f3 = FrameRenderer(sc, apps, seed=6).frame_fast(gt, 130)
    assert np.array_equal(f1, f2) and not np.array_equal(f1, f3)


def test_peak_brightness_direct_and_through_the_mirrors(mi):
    """Fig. 3.12: peaks 115–128 on the direct side, 105–120 through the mirrors."""
    sc = load_scene("dual_side_truss")
    apps = render_appearances(mi, sc, spp=16)
    sensor = SensorResponse.from_scene(sc)
    peak = {
        a.marker_id: float(np.percentile(sensor.mean_dn(a.image, sc.camera.exposure_s), 99))
        for a in apps
    }
    direct = [peak[m.id] for m in sc.markers if not m.view]
    mirror = [peak[m.id] for m in sc.markers if m.view]
    (d_lo, d_hi), (m_lo, m_hi) = fig_3_12_peaks()["right"], fig_3_12_peaks()["left"]
    assert d_lo <= min(direct) and max(direct) <= d_hi
    assert m_lo <= min(mirror) and max(mirror) <= m_hi
    assert np.mean(mirror) < np.mean(direct)
    assert photometric_factor(sc, sc.markers[0]) == pytest.approx(0.25)
    assert photometric_factor(sc, sc.markers[9]) == pytest.approx(0.25 * 0.95**2)


def test_daylight_through_an_unnamed_splitter():
    """A daylight scene with the dual-side optics names no splitter (there is no light to
    fold), yet its direct targets are seen through the 50/50 plate in front of the lens:
    half the light (T), and the mirror side R · R_plate."""
    sc = load_scene("field_girder_dual")
    assert sc.illumination.kind == "daylight" and sc.illumination.beam_splitter is None
    direct = next(m for m in sc.markers if not m.view)
    folded = next(m for m in sc.markers if m.view)
    assert photometric_factor(sc, direct) == pytest.approx(0.5)
    assert photometric_factor(sc, folded) == pytest.approx(0.5 * 0.95)
    # without the mirrors, the same target takes all the light
    bare = load_scene("field_girder")
    assert photometric_factor(bare, bare.markers[1]) == pytest.approx(1.0)


def test_sensor_model():
    s = SensorResponse(1.21e7, 13500, 13, 2)
    dist = s.level_distribution(0.0)
    assert dist.sum() == pytest.approx(1.0) and int(np.argmax(dist)) == 2
    rng = np.random.default_rng(0)
    flat = np.full((300, 300), 0.05, np.float32)
    lut = s.expose(flat, 0.002, rng, background=0.05, boxes=[]).astype(float)
    explicit = s.expose(flat, 0.002, rng).astype(float)
    # the Poissonised background and the explicit read-out draw the same distribution: a
    # z-test on the means and on the variances (90,000 pixels each) at |z| < 4 (p < 1e-4)
    n, var = flat.size, explicit.var()
    assert abs(lut.mean() - explicit.mean()) < 4 * np.sqrt(2 * var / n)
    kurt = np.mean((explicit - explicit.mean()) ** 4) / var**2
    assert abs(lut.var() - var) < 4 * var * np.sqrt(2 * (kurt - 1) / n)
    assert s.expose(np.full((4, 4), 10.0, np.float32), 0.002, rng).min() == 255  # saturates
    # the noise-free mean against the exact level distribution (Poisson shot noise ⊗
    # Gaussian read noise, rounded; scipy), whose expectation it must be below full scale
    mean_e = 0.25 * 1.21e7 * 0.002
    levels = s.level_distribution(mean_e)
    assert s.mean_dn(np.float32(0.25), 0.002) == pytest.approx(
        float(levels @ np.arange(levels.size)), abs=0.01
    )


def test_linear_shift_moves_the_centroid_exactly():
    """A blurred disk moved by the fast path's bilinear shift: its intensity centroid moves
    by the shift to 1e-4 px at every fraction, as cv2.warpAffine's bilinear warp (the
    previous fast path, whole crops) does; the compiled kernel gives the NumPy sums."""
    import cv2
    from scipy import ndimage

    from twin.render.frames import _shifted_mean, linear_shift

    yy, xx = np.mgrid[0:64, 0:64]
    disk = np.clip(9.5 - np.hypot(xx - 31.3, yy - 30.8), 0, 1).astype(np.float32)

    def centroid(img):
        return np.array([(img * xx).sum(), (img * yy).sum()]) / img.sum()

    c0 = centroid(disk)
    for f in np.linspace(0.011, 0.989, 29):
        d = np.array([2 + f, -1.0 - 0.7 * f])
        moved = linear_shift(disk, *d)
        np.testing.assert_allclose(centroid(moved) - c0, d, atol=1e-4)
        m = np.float32([[1, 0, d[0]], [0, 1, d[1]]])
        cv = cv2.warpAffine(disk, m, disk.shape[::-1], flags=cv2.INTER_LINEAR)
        np.testing.assert_allclose(moved, cv, atol=2e-3)  # the same bilinear warp
    shifts = np.array([[0.3, -0.2], [1.7, 0.45], [-2.25, 3.5]])
    mean = sum(linear_shift(disk, *d) for d in shifts) / 3
    # the compiled sums against an independent implementation of the same interpolation
    # (SciPy's order-1 spline, zeros outside the grid), not against its own formula
    scipy_mean = sum(
        ndimage.shift(disk.astype(float), (dy, dx), order=1, mode="grid-constant")
        for dx, dy in shifts
    )
    np.testing.assert_allclose(_shifted_mean(disk, shifts), scipy_mean / 3, atol=2e-6)
    np.testing.assert_allclose(_shifted_mean(disk, shifts), mean, rtol=1e-5, atol=1e-6)


def test_boxed_read_out_is_the_explicit_one():
    """Explicit noise only in the boxes' pixels that differ from the background, all boxes
    in one read-out, the compiled read-out: the same DNs as drawing every pixel of a box
    explicitly (pixels at the background get the background's exact distribution)."""
    import twin.render.sensor_model as sm

    s = SensorResponse(1.21e7, 13500, 13, 2)
    img = np.zeros((40, 50), np.float32)
    img[5:15, 5:20] = np.linspace(0.01, 0.3, 150, dtype=np.float32).reshape(10, 15)
    img[20:30, 30:45] = 0.2
    boxes = [(5, 5, 10, 15), (20, 30, 10, 15)]
    a = s.expose(img, 0.002, np.random.default_rng(3), boxes=boxes)
    explicit = s.expose(img, 0.002, np.random.default_rng(4))
    assert (a[img == 0] <= 4).all()  # the background: dark level 2 ± read noise
    lit = img > 0
    assert abs(a[lit].astype(float).mean() - explicit[lit].astype(float).mean()) < 2.0
    kernels = sm._read_out_kernel, sm._scatter_kernel
    try:
        sm._read_out_kernel = sm._scatter_kernel = lambda: None
        b = s.expose(img, 0.002, np.random.default_rng(3), boxes=boxes)
    finally:
        sm._read_out_kernel, sm._scatter_kernel = kernels
    np.testing.assert_array_equal(a, b)  # compiled and NumPy paths: the same DNs


def test_image_irradiance_falls_as_one_over_f_number_squared():
    sc = load_scene("dual_side_truss")
    f16 = sc.model_copy(update={"lens": sc.lens.model_copy(update={"f_number": 16.0})})
    a, b = SensorResponse.from_scene(sc), SensorResponse.from_scene(f16)
    assert b.electrons_per_radiance_s == pytest.approx(4 * a.electrons_per_radiance_s)


def test_camera_sway_moves_every_marker_alike():
    sc = load_scene("dual_side_truss")
    sway = sc.camera.model_copy(
        update={"sway_amplitude_rad": (2e-5, 1e-5), "sway_frequency_hz": 3.0}
    )
    sc = sc.model_copy(update={"camera": sway})
    fid = sc.markers[0]  # a fiducial on the front pedestal: only the camera moves it
    p = virtual_position(sc, fid, fid.position_m)
    uv = np.array([camera_at(sc, t).project(p) for t in np.linspace(0, 1 / 3, 20)])
    span = uv.max(axis=0) - uv.min(axis=0)
    f_px = 0.41 / PITCH
    assert span[1] == pytest.approx(2 * 2e-5 * f_px, rel=0.05)
    assert span[0] == pytest.approx(2 * 1e-5 * f_px, rel=0.05)


def test_render_command_writes_frames_and_truth(cli, tmp_path):
    out = tmp_path / "run"
    res = cli(
        "render",
        "dual_side_truss",
        "--out",
        str(out),
        "--frames",
        "118:126",
        "--spp",
        "8",
        "--workers",
        "1",
    )
    assert res.code == 0, res.err
    pngs = sorted((out / "frames").iterdir())
    assert [p.name for p in pngs] == [f"frame_{k:06d}.png" for k in range(118, 126)]
    frame = cv2.imread(str(pngs[0]), cv2.IMREAD_UNCHANGED)
    assert frame.shape == (2048, 752) and frame.dtype == np.uint8
    assert 100 < frame.max() < 140 and np.median(frame) == 2  # dark background level
    meta = json.loads((out / "render.json").read_text())
    assert len(meta["markers"]) == 18 and meta["frames"] == [118, 126]
    assert (out / "ground_truth.npz").exists() and (out / "scene.toml").exists()
    bad = cli("render", "dual_side_truss", "--out", str(out), "--frames", "5:99999")
    assert bad.code == 2 and "--frames" in bad.err


def test_printed_targets_in_daylight(mi):
    """Ch. 4: 60 mm speckle targets lit by the sky, on a grey backdrop."""
    sc = load_scene("field_girder")
    sc = sc.model_copy(update={"markers": sc.markers[1:3]})
    apps = render_appearances(mi, sc, spp=16)
    for app in apps:
        img = app.image
        corners = np.concatenate([img[:4, :4].ravel(), img[-4:, -4:].ravel()])
        assert corners.mean() == pytest.approx(sc.illumination.background_radiance, rel=0.1)
        c = img.shape[0] // 2
        core = img[c - 10 : c + 10, c - 10 : c + 10]
        sky = sc.illumination.radiance
        assert core.std() > 0.15 * sky  # a speckle pattern, not a flat patch
        assert 0.0 < core.min() < 0.2 * sky and 0.6 * sky < core.max() < 1.2 * sky  # 0.05–0.9


def test_explicit_mirrors_confirm_the_unfolding(mi):
    """Markers 9 and 17 rendered with the splitter and plate mirror as geometry appear where
    the unfolded render puts them, once Mitsuba's known ray offsets at the mirrors
    (predicted_offset_shift_px, ~9 px) are added, to 0.15 px; same size; 3.9 % dimmer
    (0.961 = T² + R of the prism face's Fresnel terms: the internal double pass that the
    unfolded render also returns is lost, docs/rendering.md)."""
    from twin.render.appearance import marker_crops
    from twin.render.explicit import explicit_mirror_crop, predicted_offset_shift_px

    sc = load_scene("dual_side_truss")
    crops = marker_crops(sc)
    for i in (9, 17):
        mk, crop = sc.markers[i], crops[i]
        unfolded = render_crop(
            mi, sc, mk, virtual_position(sc, mk, mk.position_m), crop, spp=64, seed=1
        )
        explicit = explicit_mirror_crop(mi, sc, mk, crop, spp=256, seed=1)
        residual = (
            centroid(explicit, crop) - centroid(unfolded, crop) - predicted_offset_shift_px(sc, mk)
        )
        # the cube mapped back by the inverse of the unfolding: the column remainder of
        # ~1.2 px (the forward map's 2.29° tilt) is gone
        assert abs(residual[1]) < 0.15 and abs(residual[0]) < 0.25, residual
        sizes = []
        for img in (unfolded, explicit):
            plateau = np.median(img[img > 0.5 * img.max()])
            sizes.append(2 * np.sqrt((img > 0.3 * plateau).sum() / np.pi))
        assert sizes[1] == pytest.approx(sizes[0], abs=2.5)
        assert explicit.sum() == pytest.approx(0.961 * unfolded.sum(), rel=0.02)  # docs


def test_an_led_seen_through_explicit_mirrors_is_as_bright_as_unfolded(mi):
    """Self-luminous (no coaxial return path): the splitter and plate mirror as geometry pass
    exactly R·R_plate of the light, the factor the unfolded render applies — so the 3.9 %
    the coaxial cube loses in the explicit render is on its way back, not the camera's."""
    from twin.render.appearance import marker_crops
    from twin.render.explicit import explicit_mirror_crop

    base = load_scene("dual_side_truss")
    ill = base.illumination.model_copy(update={"kind": "self_luminous"})
    led = base.markers[9].model_copy(update={"kind": "led"})
    markers = tuple(led if m.id == 9 else m for m in base.markers)
    sc = base.model_copy(update={"illumination": ill, "markers": markers})
    crop = marker_crops(sc)[9]
    unfolded = render_crop(
        mi, sc, led, virtual_position(sc, led, led.position_m), crop, spp=64, seed=1
    )
    explicit = explicit_mirror_crop(mi, sc, led, crop, spp=64, seed=1)
    assert explicit.sum() == pytest.approx(unfolded.sum(), rel=0.005)


def test_fast_path_refuses_a_marker_leaving_its_crop(mi, moving_pair):
    from twin.errors import TwinError
    from twin.render.appearance import motion_margin_px

    sc, gt = moving_pair
    margin = motion_margin_px(sc, gt.marker_displacement_m)
    assert 4 < margin < 20  # ~1 mm of tap motion at 0.1 mm/px, plus 4 px
    tight = render_appearances(mi, sc, spp=4, margin_px=0)
    with pytest.raises(TwinError, match="beyond its 0 px crop margin"):
        FrameRenderer(sc, tight).radiance_fast(gt, 125)


def test_frame_fast_and_the_compiled_read_out_are_the_numpy_paths_bit_for_bit(
    mi, moving_pair, monkeypatch
):
    """The fused kernels (the shifted window added in place, the lit boxes read out in one
    pass, the reused radiance buffer) give the very frames of the NumPy slicing, masks
    and a fresh buffer, frame after frame (an unrelated frame drawn in between)."""
    import twin.render.frames as frames_mod
    import twin.render.sensor_model as sensor_mod

    sc, gt = moving_pair
    apps = render_appearances(mi, sc, spp=16, seed=5)
    fused = FrameRenderer(sc, apps, seed=5)
    new = []
    for k in range(120, 150, 3):
        fused.radiance_fast(gt, k + 1)  # another frame in between must not leak
        new.append(fused.frame_fast(gt, k))
    saved = frames_mod.compiled
    monkeypatch.setattr(
        frames_mod, "compiled", lambda n: None if n == "add_shifted_mean" else saved(n)
    )
    monkeypatch.setattr(sensor_mod, "_regions_kernels", lambda: (None, None))
    plain = FrameRenderer(sc, apps, seed=5)
    old = []
    for k in range(120, 150, 3):
        radiance, lit = plain.lit_fast(gt, k)  # a fresh buffer each time
        old.append(plain.expose(radiance, k, lit=lit))
    assert all(np.array_equal(a, b) for a, b in zip(new, old, strict=True))
    assert any(np.any(a != a.flat[0]) for a in new)  # the frames hold markers


def test_frames_from_worker_processes_are_exact_inside_the_rois(mi, moving_pair, tmp_path):
    """Two processes draw the frames; the tracker's ROIs are what this process draws, and
    the sampled frames the workers write as PNG are the whole frames."""
    import functools

    from twin.jobs.parallel_frames import parallel_frames
    from twin.jobs.render_track import write_sample
    from twin.tracking.rois import rois_from_scene

    sc, gt = moving_pair
    apps = render_appearances(mi, sc, spp=16, seed=5)
    fr = FrameRenderer(sc, apps, seed=5)
    rois = rois_from_scene(sc)
    got = list(
        parallel_frames(
            fr,
            gt,
            range(100, 160),
            rois,
            workers=2,
            whole_every=25,
            on_whole=functools.partial(write_sample, tmp_path),
        )
    )
    assert [k for k, _ in got] == list(range(100, 160))
    names = [f"frame_{k:06d}.png" for k in (100, 125, 150)]
    assert sorted(p.name for p in tmp_path.iterdir()) == names
    for k, frame in got:
        here = fr.frame_fast(gt, k)
        if k % 25 == 0:
            png = cv2.imread(str(tmp_path / f"frame_{k:06d}.png"), cv2.IMREAD_UNCHANGED)
            assert np.array_equal(png, here)
        for r in rois:
            box = (slice(r.y0, r.y0 + r.height), slice(r.x0, r.x0 + r.width))
            assert np.array_equal(frame[box], here[box])


def _dimmed(kind: str):
    """A single marker at 9 m, its source at a fifth of cc_truss's (below saturation)."""
    sc = single_marker_scene(9.0, kind)
    ill = sc.illumination.model_copy(update={"radiance": 0.2 * sc.illumination.radiance})
    return sc.model_copy(update={"illumination": ill})


def _tilted_renders(mi, sc, tilts):
    """Per tilt: the rendered flux, the median plateau (DN) and the planner's peak (DN)."""
    from twin.plan.brightness import marker_brightness

    mk = sc.markers[0]
    crop = crop_around(camera_model(sc).project(mk.position_m), 150)
    sensor = SensorResponse.from_scene(sc)
    out = {}
    for deg in tilts:
        m = mk.model_copy(update={"mount_tilt_deg": deg})
        s = sc.model_copy(update={"markers": (m,)})
        img = render_crop(mi, s, m, m.position_m, crop, spp=64, seed=2)
        dn = sensor.mean_dn(img[img > 0.5 * img.max()], s.camera.exposure_s)
        out[deg] = (float(img.sum()), float(np.median(dn)), marker_brightness(s)[0].peak_dn)
    return out


def test_a_tilted_corner_cube_returns_what_eckhardts_model_says(mi):
    """The rendered cube's flux against its mounting tilt follows the Fresnel paths and
    Eckhardt's effective area of a circular cube corner (twin.optics.retro); its plateau,
    and the planner's predicted peak, fall from T² + R + T·R·T to T² as the front face's
    reflections stop coming back."""
    from twin.optics.retro import cube_corner_effective_area, cube_corner_return, fresnel_normal
    from twin.render.geometry import N_BK7

    assert fresnel_normal(1.5) == pytest.approx(0.04)  # ((1.5 − 1)/(1.5 + 1))²
    assert cube_corner_effective_area(0.0, N_BK7) == 1.0
    assert cube_corner_return(0.0, 1.5) == pytest.approx(0.96**2 + 0.04 + 0.96 * 0.04 * 0.96)
    got = _tilted_renders(mi, _dimmed("corner_cube"), (0.0, 1.0, 2.29, 5.0))
    for deg, (_, plateau, planned) in got.items():
        assert plateau == pytest.approx(planned, rel=0.015), (deg, plateau, planned)
    for deg in (1.0, 2.29, 5.0):
        expected = cube_corner_return(np.radians(deg), N_BK7, 1.000277) / cube_corner_return(
            0.0, N_BK7, 1.000277
        )
        assert got[deg][0] / got[0.0][0] == pytest.approx(expected, abs=0.006), deg


def test_a_hollow_corner_cube_returns_three_aluminium_reflections(mi):
    """Three aluminium mirrors at 54.74° (Rakić's n, k at 550 nm): 0.758 of the light, not
    all of it as the planner took before; tilted, the same plateau on Eckhardt's area
    without refraction."""
    from twin.optics.retro import cube_corner_effective_area, hollow_cube_return

    assert hollow_cube_return(0.0) == pytest.approx(0.7584, abs=5e-4)
    got = _tilted_renders(mi, _dimmed("hollow_corner_cube"), (0.0, 3.0))
    for deg, (_, plateau, planned) in got.items():
        assert plateau == pytest.approx(planned, rel=0.015), (deg, plateau, planned)
    # the flux falls a little slower than the circular model without refraction (0.921
    # against 0.904 at 3°; not explained — the faces' reflectance changing with the
    # tilt is neglected there)
    ratio = got[3.0][0] / got[0.0][0]
    assert ratio == pytest.approx(cube_corner_effective_area(np.radians(3.0), 1.0), abs=0.025)


def _fitted_disk(img: np.ndarray) -> tuple[float, float]:
    """Radius and blur radius (px) of the pillbox-blurred disk that best fits ``img``."""
    from scipy.optimize import least_squares

    from twin.plan.noise import disk_image

    h, w = img.shape
    cx = img.sum(0) @ np.arange(w) / img.sum()
    cy = img.sum(1) @ np.arange(h) / img.sum()
    r0 = np.sqrt((img > 0.5 * img.max()).sum() / np.pi)

    def misfit(p):
        level, r, b, x, y = p
        model = level * disk_image(r, max(b, 0.01), (x, y), img.shape, subsamples=8)
        return (model - img).ravel()

    fit = least_squares(misfit, [img.max(), r0, 1.0, cx, cy], x_scale=[img.max(), 1, 1, 1, 1])
    return float(fit.x[1]), float(fit.x[2])


@pytest.mark.parametrize("kind", ["corner_cube", "hollow_corner_cube"])
def test_a_cubes_image_is_its_rim_seen_further_away(mi, kind):
    """A cube corner returns a ray along the point reflection of its line through the apex,
    so the camera's diverging rays near the rim leave it outside and are stopped: the
    rendered image's radius is the aperture's over 1 + 2a/(nZ) (twin.optics.retro.
    retro_rim_scale), which the planner's image now holds: a 15 mm cube 9 m away renders
    0.012 (solid) and 0.017 px (hollow) inside it — the rendered rim is a 96-gon, whose
    area is a circle's 0.036 % smaller in radius, 0.022 px here — where the bare aperture
    is 0.11 and 0.17 px too large (a 0.1 px error decides a sharp binarised image's pixel
    locking)."""
    from twin.plan.brightness import image_terms

    sc = _dimmed(kind)
    mk = sc.markers[0].model_copy(update={"diameter_m": 0.015})
    sc = sc.model_copy(update={"markers": (mk,)})
    lay = scene_layout(sc)
    crop = crop_around(camera_model(sc).project(mk.position_m), 150)
    img = render_crop(mi, sc, mk, mk.position_m, crop, spp=256, seed=3).astype(float)
    radius, _ = _fitted_disk(img)
    planned = image_terms(sc, lay)[0][1]
    bare = (lay.markers[0].apparent_diameter_px - lay.markers[0].blur_px) / 2
    assert radius == pytest.approx(planned, abs=0.025), (radius, planned, bare)
    assert bare - radius > 0.09
