"""The planner's accuracy model from first principles (twin.plan.noise): its linearisation
against Monte Carlo through the sensor's own read-out and the tracker's own estimators, and
the model against `twin run` on random scenes it was never fitted to."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.plan.noise import MarkerImage, binary_centroid_stats, weighted_centroid_stats
from twin.render.sensor_model import SensorResponse
from twin.tracking.centroid import binary_moments, weighted_centroid


@pytest.mark.parametrize(
    ("blur_r", "read_noise_e", "peak_dn"),
    [(0.4, 5.0, 200.0), (4.0, 13.0, 120.0), (9.0, 25.0, 60.0)],
)
def test_centroid_scatter_against_monte_carlo(blur_r, read_noise_e, peak_dn):
    """Binarised and weighted centroids of 600 noisy read-outs (Poisson-Gaussian sensor,
    rounded DN) of a blurred disk: their standard deviation within 12 % of the linearised
    per-pixel formula, from a sharp edge (few pixels near θ) to a soft one."""
    sensor = SensorResponse(1.2e7, 13500.0, read_noise_e, 2.0)
    image = MarkerImage(14.3, blur_r, peak_dn / sensor.gain_dn_per_e, 0.0, (30.37, 29.81), (61, 61))
    e = image.at()
    rng = np.random.default_rng(1)
    frames = np.stack([sensor._read_out(e.ravel(), rng).reshape(e.shape) for _ in range(600)])
    x, y = binary_moments(frames, 10.0).centroid
    b = binary_centroid_stats(e, sensor, 10.0)
    assert x.std() == pytest.approx(b.sigma_x_px, rel=0.12)
    assert y.std() == pytest.approx(b.sigma_y_px, rel=0.12)
    assert abs(x.mean() - b.x_px) < 3 * b.sigma_x_px / np.sqrt(600) + 1e-3
    wx, wy = weighted_centroid(frames, 10.0)
    w = weighted_centroid_stats(e, sensor, 10.0)
    assert wx.std() == pytest.approx(w.sigma_x_px, rel=0.12)
    assert wy.std() == pytest.approx(w.sigma_y_px, rel=0.12)


@pytest.mark.parametrize(("side_px", "blur_r"), [(30, 1.5), (30, 3.0), (50, 2.0)])
def test_dic_record_error_against_monte_carlo(side_px, blur_r):
    """A printed target (the render's speckle print, pixel-integrated and blurred) moved
    by an exact Fourier shift, 40 quiet frames then 120 at random sub-pixel positions,
    read out through the sensor and tracked by the run's DIC against the first frame,
    rest position the quiet frames' mean: the RMSE within 0.8–1.25× the planner's
    figure — one frame's σ (Pan et al.), √(1 + 1/40) for the rest mean, DIC's own error
    on the noise-free image (measured 0.87–1.04×). Pan et al.'s σ for two independent
    images (× √2) reads 0.62–0.75× here: the reference frame's noise moves every frame's
    answer alike and the rest position takes it out."""
    from twin.plan.accuracy import dic_systematic_px, printed_image
    from twin.plan.noise import dic_sigma_px
    from twin.render.frames import fourier_shift
    from twin.tracking.dic import DicOptions, track_dic
    from twin.tracking.rois import Roi

    sensor = SensorResponse(1.0, 20000.0, 12.0, 0.0, 8)
    rng = np.random.default_rng(1)
    pad, n_rest, half = 30, 40, side_px // 2
    big = np.pad(1500 * printed_image(side_px, blur_r, 7, margin_px=12), pad, mode="edge")
    shifts = np.zeros((160, 2))
    shifts[n_rest:] = rng.uniform(-1.5, 1.5, (120, 2))
    c = big.shape[0] // 2
    sigma = np.array(dic_sigma_px(big[c - half : c + half + 1, c - half : c + half + 1], sensor))
    core = big[pad - 4 : 4 - pad, pad - 4 : 4 - pad] * sensor.gain_dn_per_e
    bias = dic_systematic_px(core, 2 * half + 1, shifts[n_rest : n_rest + 40], 255)
    predicted = np.hypot(sigma * np.sqrt(1 + 1 / n_rest), bias)
    frames = []
    for k, (dx, dy) in enumerate(shifts):
        e = np.clip(fourier_shift(big, dx, dy), 0, None)
        frames.append((k, sensor._read_out(e.ravel(), rng).reshape(e.shape)))
    roi = Roi(0, c - half, c - half, 2 * half + 1, 2 * half + 1)
    tr = track_dic(frames, [roi], options=DicOptions())
    d = np.stack([tr.x_px[:, 0], tr.y_px[:, 0]], 1)
    err = (d - d[:n_rest].mean(0)) - (shifts - shifts[:n_rest].mean(0))
    rmse = np.sqrt(np.mean(err[n_rest:] ** 2, axis=0))
    assert ((rmse >= 0.8 * predicted) & (rmse <= 1.25 * predicted)).all(), (rmse, predicted)
    assert (rmse < 0.8 * np.sqrt(2) * sigma).all()  # the two-image figure is too large


def test_a_blurred_image_averages_over_edge_pixels():
    """The same noise through a sharp and a 10 px-blurred edge: the blurred binary image has
    many more pixels near θ, each flipping, yet their average is what the centroid reads —
    it scatters more than the sharp one but stays well below 0.1 px (§3.2.2: defocus does
    not ruin the centroid)."""
    sensor = SensorResponse(1.2e7, 13500.0, 13.0, 2.0)
    peak = 150 / sensor.gain_dn_per_e
    sharp = binary_centroid_stats(
        MarkerImage(20, 0.3, peak, 0, (40.2, 40.4), (81, 81)).at(), sensor, 10
    )
    soft = binary_centroid_stats(
        MarkerImage(20, 5.0, peak, 0, (40.2, 40.4), (81, 81)).at(), sensor, 10
    )
    assert sharp.sigma_x_px < soft.sigma_x_px < 0.1


#: Held-out scenes (twin.validate.random_scenes seeds) the test measures: printed targets on
#: a truss (DIC), LEDs on a truss, corner cubes on a hazy girder, a 35 px-blurred LED truss.
HELD_OUT = (1005, 1003, 1013, 1010)


def test_planned_resolution_against_twin_run_on_random_scenes(cli, tmp_path):
    """Four random scenes the model was never fitted to, each run by `twin run` (256 spp):
    every moving marker axis's measured RMSE within 0.5–2× the planned per-axis resolution
    and ≥ 90 % of them within 0.67–1.5× (43 of 44 when written; experiments/noise_holdout.py
    runs 30 such scenes at 1,024 spp: 96.5 % within 0.67–1.5×, docs/planning.md)."""
    from twin.plan.planner import plan, predictions
    from twin.scene import save_scene
    from twin.validate.random_scenes import random_scene

    ratios = []
    for seed in HELD_OUT:
        sc = random_scene(seed)
        assert plan(sc).problems == []
        path = save_scene(sc, tmp_path / f"s{seed}.toml")
        out = tmp_path / f"run{seed}"
        assert cli("run", str(path), "--out", str(out)).code == 0
        pred = {p.id: p for p in predictions(sc)}
        for m in json.loads((out / "summary.json").read_text())["markers"]:
            if m["role"] == "reference":
                continue
            p = pred[m["marker"]]
            noise = p.noise_lateral_mm if m["axis"] == "lateral" else p.noise_vertical_mm
            ratios.append(m["rmse_mm"] / np.hypot(noise, p.haze_mm or 0.0))
    ratios = np.array(ratios)
    assert len(ratios) == 44
    assert ((ratios >= 0.5) & (ratios <= 2.0)).all(), ratios.round(2)
    assert np.mean((ratios >= 1 / 1.5) & (ratios <= 1.5)) >= 0.9, ratios.round(2)
