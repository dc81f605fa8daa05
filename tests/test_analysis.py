"""Modal identification against known modes: synthetic records and the twin's own truss."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from twin.analysis.identify import identify_modes
from twin.analysis.mac import mac
from twin.analysis.spectra import amplitude_spectrum, common_peaks, pick_peaks
from twin.analysis.ssi import ssi_cov
from twin.scene import load_scene
from twin.structure.kinematics import marker_shapes
from twin.structure.response import modal_response
from twin.structure.simulate import simulate

FS = 240.0
FREQS = np.array([9.8, 15.6, 31.0])
ZETAS = np.array([0.02, 0.04, 0.015])


def records(seconds: float, *, ambient: bool, seed: int = 0):
    t = np.arange(0, seconds, 1 / FS)
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((len(t), 3)) if ambient else np.zeros((len(t), 3))
    q0 = None if ambient else [1e-3, 0.7e-3, 0.4e-3]
    q, _ = modal_response(2 * np.pi * FREQS, ZETAS, p, 1 / FS, q0=q0)
    shapes = rng.standard_normal((18, 3))
    y = q @ shapes.T
    return y + 0.01 * y.std() * rng.standard_normal(y.shape), shapes


def tracks_csv(path, y, channels, fs=FS):
    """A tidy tracks table (mm column) with channel j of ``y`` as ``channels[j]``."""
    lines = ["time_s,frame,marker,axis,position_px,px,mm,flags"]
    for k in range(len(y)):
        for j, (marker, axis) in enumerate(channels):
            lines.append(f"{k / fs},{k},{marker},{axis},0,0,{y[k, j]},")
    path.write_text("\n".join(lines))
    return path


def matched(modes, f):
    return min(modes, key=lambda m: abs(m.frequency_hz - f))


def test_half_power_damping_of_a_free_decay():
    t = np.arange(0, 10, 1 / FS)
    q, _ = modal_response(
        np.array([2 * np.pi * 9.8]), np.array([0.02]), np.zeros((len(t), 1)), 1 / FS, q0=[1.0]
    )
    f, a = amplitude_spectrum(q[:, 0], FS, window="boxcar", zero_pad=8)
    (peak,) = pick_peaks(f, a, count=1)
    assert peak.frequency_hz == pytest.approx(9.8, abs=0.02)
    assert peak.damping_ratio == pytest.approx(0.02, rel=0.10)  # Eq. (2.12)


@pytest.mark.parametrize("ambient", [False, True], ids=["free decay", "ambient"])
def test_ssi_finds_known_modes(ambient):
    # free decay: 10 s; ambient: 60 s (on 10 s of white-noise response the damping of a
    # 2 %, 10 Hz mode has a ~28 % standard deviation — no estimator can do 20 % reliably)
    y, shapes = records(60.0 if ambient else 10.0, ambient=ambient)
    modes, poles = ssi_cov(y, FS)
    assert any(p.stable for ps in poles for p in ps)
    for k, (f, z) in enumerate(zip(FREQS, ZETAS, strict=True)):
        m = matched(modes, f)
        assert m.frequency_hz == pytest.approx(f, rel=5e-3)
        assert m.damping_ratio == pytest.approx(z, rel=0.2)
        assert mac(m.shape, shapes[:, k]) > 0.99


def test_common_peaks_across_channels():
    y, _ = records(10.0, ambient=False)
    f, a = amplitude_spectrum(y, FS, zero_pad=4)
    peaks = [pick_peaks(f, a[:, j], count=3, min_hz=2) for j in range(4)]
    common = common_peaks(peaks)
    assert any(abs(c - 9.8) < 0.15 for c in common)


def test_truss_modes_from_its_simulated_markers():
    """The twin's own closed loop below the camera: a tap with a lateral component on the
    dual-side truss; SSI on the 18 markers' true lateral and vertical motion gives the
    first vertical and lateral FE frequencies within 1 % and MAC ≥ 0.95 with FE shapes."""
    sc = load_scene("dual_side_truss")
    load = sc.load.model_copy(
        update={"tap_direction": (0.5, -1.0, 0.0), "tap_nodes": ("upper_right_3",)}
    )
    sc = sc.model_copy(update={"load": load})
    gt, model, basis = simulate(sc)
    rng = np.random.default_rng(1)
    moving = [i for i, m in enumerate(sc.markers) if not m.fiducial]
    d = gt.marker_displacement_m[:, moving, :2].reshape(len(gt.times_s), -1) * 1e3
    d = d + 2e-4 * rng.standard_normal(d.shape)  # 0.2 µm measurement noise
    chans = [(sc.markers[i].id, ax) for i in moving for ax in ("lateral", "vertical")]
    found = identify_modes(d, chans, FS, start_s=0.55).modes
    shapes_fe = marker_shapes(model, basis.shapes, sc.markers)[moving][:, :2, :]
    for kind in ("vertical", "lateral"):
        k = basis.first(kind)
        f_fe = basis.frequencies_hz[k]
        m = min(found, key=lambda e: abs(e.frequency_hz - f_fe))
        assert m.frequency_hz == pytest.approx(f_fe, rel=0.01), kind
        vec = np.array(
            [m.shape[str(sc.markers[i].id)][ax] for i in moving for ax in ("lateral", "vertical")]
        )
        assert mac(vec, shapes_fe[:, :, k].ravel()) >= 0.95, kind


def test_analyze_command(cli, tmp_path):
    y, _ = records(10.0, ambient=False)
    path = tracks_csv(
        tmp_path / "tracks.csv", y, [(j, a) for j in range(9) for a in ("lateral", "vertical")]
    )
    res = cli("analyze", str(path), "--fs", "240", "--json")
    assert res.code == 0, res.err
    modes = json.loads(res.out)
    assert {"frequency_hz", "damping_ratio", "direction", "shape"} <= set(modes[0])
    assert any(abs(m["frequency_hz"] - 9.8) < 0.05 for m in modes)
    bad = cli("analyze", str(tmp_path / "missing.csv"), "--fs", "240")
    assert bad.code == 2 and "no such tracks file" in bad.err


def test_field_analysis_tools():
    from twin.analysis.field import (
        bandpass,
        deflection_events,
        differential_displacement,
        displacement_spectrogram,
    )

    fs = 60.0
    t = np.arange(0, 60, 1 / fs)
    slow = 2e-3 * np.exp(-(((t - 20) / 1.5) ** 2))  # a truck's quasi-static pass
    ringing = 3e-4 * np.sin(2 * np.pi * 3.0 * t) * (t > 20) * np.exp(-(t - 20).clip(0) / 3)
    mid, support = slow + ringing, 0.1 * slow
    d = differential_displacement(mid, support)
    np.testing.assert_allclose(d, 0.9 * slow + ringing)
    f, tt, s = displacement_spectrogram(mid, fs)
    assert f.max() <= fs / 4 + 1e-9 and np.diff(tt).mean() == pytest.approx(2 / fs, abs=1e-9)
    k = np.argmin(np.abs(tt - 23))
    assert f[np.argmax(s[f > 1.5, k]) + np.sum(f <= 1.5)] == pytest.approx(3.0, abs=0.5)
    band = bandpass(mid, fs, 2.5, 3.5)
    assert (
        np.abs(band[(t > 25) & (t < 30)]).max() > 0.5 * np.abs(ringing[(t > 25) & (t < 30)]).max()
    )
    assert np.abs(band[t < 15]).max() < 1e-5  # the quasi-static pass is removed
    events = deflection_events(d, fs, 25.0, threshold_m=1e-3)
    assert len(events) == 1 and events[0].time_s == pytest.approx(20, abs=0.5)
    assert events[0].limit_m == pytest.approx(25 / 800) and events[0].passes
    # the mid-span marker lost over the peak: no peak from the samples that were left (it
    # was the largest of them, read with the lost ones as 0), the event still listed
    lost = d.copy()
    lost[(t > 19.0) & (t < 21.5)] = np.nan
    (gone,) = deflection_events(lost, fs, 25.0, threshold_m=1e-3)
    assert gone.peak_m is None and gone.passes is None
    assert gone.time_s == pytest.approx(20, abs=1.0)
    assert gone.reason.startswith("the deflection is lost in 149 of ")
    few = d.copy()
    few[(t > 20.5) & (t < 20.6)] = np.nan  # 6 samples off the peak: the peak stands
    (kept,) = deflection_events(few, fs, 25.0, threshold_m=1e-3)
    assert kept.peak_m == pytest.approx(events[0].peak_m)
    with pytest.raises(ValueError, match="inside"):
        bandpass(mid, fs, 1.0, 40.0)


def test_sliding_ssi_follows_a_frequency_change():
    from twin.analysis.ssi import ssi_tracking

    rng = np.random.default_rng(0)
    parts = []
    for f in (9.8, 11.7):  # e.g. deck plates removed half-way through
        t = np.arange(0, 10, 1 / FS)
        q, _ = modal_response(
            np.array([2 * np.pi * f]), np.array([0.02]), rng.standard_normal((len(t), 1)), 1 / FS
        )
        parts.append(q @ rng.standard_normal((1, 6)))
    y = np.vstack(parts) + 1e-4 * rng.standard_normal((2 * len(t), 6))
    track = ssi_tracking(y, FS, window=960, step=480)
    first = [
        min(m, key=lambda x: abs(x.frequency_hz - 9.8)).frequency_hz for _, m in track[:3] if m
    ]
    last = [
        min(m, key=lambda x: abs(x.frequency_hz - 11.7)).frequency_hz for _, m in track[-3:] if m
    ]
    assert first and last
    assert np.median(first) == pytest.approx(9.8, rel=0.02)
    assert np.median(last) == pytest.approx(11.7, rel=0.02)


def test_analyze_writes_plots(cli, tmp_path):
    """The plots of a free decay of three known modes, and the modes they show: each
    credible mode at its true frequency and damping."""
    y, _ = records(10.0, ambient=False)
    path = tracks_csv(tmp_path / "tracks.csv", y[:, :3], [(j, "vertical") for j in range(3)])
    res = cli("analyze", str(path), "--fs", "240", "--plots", str(tmp_path / "p"), "--json")
    assert res.code == 0, res.err
    credible = [m for m in json.loads(res.out) if m["credible"]]
    assert len(credible) == len(FREQS)
    by_frequency = sorted(credible, key=lambda m: m["frequency_hz"])
    for m, f, z in zip(by_frequency, FREQS, ZETAS, strict=True):
        assert m["frequency_hz"] == pytest.approx(f, rel=0.005)
        assert m["damping_ratio"] == pytest.approx(z, rel=0.2)
    names = sorted(p.name for p in (tmp_path / "p").iterdir())
    assert names == ["mode_shapes.png", "spectra.png", "spectrogram.png", "stabilisation.png"]
    for n in names:
        png = (tmp_path / "p" / n).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_torsion_and_fe_comparison():
    from twin.analysis.identify import compare_with_fe, torsion_channels

    sc = load_scene("dual_side_truss")
    load = sc.load.model_copy(update={"tap_nodes": ("upper_right_4",)})  # one side: twists
    sc = sc.model_copy(update={"load": load})
    gt, _, basis = simulate(sc)
    moving = [i for i, m in enumerate(sc.markers) if not m.fiducial]
    d = gt.marker_displacement_m[:, moving, :2].reshape(len(gt.times_s), -1) * 1e3
    chans = [(sc.markers[i].id, ax) for i in moving for ax in ("lateral", "vertical")]
    # a known rigid rotation θ(t) of every cross-section about the bridge axis (through
    # x = 0.05 m, y = 0): a marker at (x, y) moves by θ·(−(y − 0), x − 0.05)
    theta = 1e-3 * np.sin(2 * np.pi * 3.0 * gt.times_s)  # rad
    rigid = np.zeros_like(d)
    for j, (mid, ax) in enumerate(chans):
        x, y, _ = next(m.position_m for m in sc.markers if m.id == mid)
        rigid[:, j] = theta * (x - 0.05 if ax == "vertical" else -y) * 1e3  # mm
    twist, names = torsion_channels(rigid, chans, sc)
    assert len(names) == 7 and names[0] == (1, "torsion")
    # every right/left pair at one station recovers θ (mm per m = mrad)
    np.testing.assert_allclose(twist, np.repeat(theta[:, None] * 1e3, 7, axis=1), atol=1e-9)
    found = identify_modes(
        d + 2e-4 * np.random.default_rng(0).standard_normal(d.shape), chans, FS, start_s=0.55
    )
    compared = compare_with_fe(found.modes, sc)
    assert all(m.mac is None for m in found.modes)  # the input is left as it was
    first = min(
        compared, key=lambda m: abs(m.frequency_hz - basis.frequencies_hz[basis.first("vertical")])
    )
    assert first.fe_kind == "vertical" and first.mac > 0.95
    # the same shape at 60 % of the first FE frequency is no FE mode, whatever its MAC
    f1 = float(basis.frequencies_hz.min())
    far = compare_with_fe([replace(first, frequency_hz=0.6 * f1)], sc)[0]
    assert far.fe_frequency_hz is None and far.mac is None


def test_field_plots_and_deflection_events(cli, tmp_path):
    fs = 60.0
    t = np.arange(0, 30, 1 / fs)
    pulse = -3.0 * np.exp(-(((t - 12) / 1.2) ** 2))  # mm, a truck at mid-span
    rng = np.random.default_rng(0)
    lines = ["time_s,frame,marker,axis,position_px,px,mm,flags"]
    for k in range(len(t)):
        for mid in range(8):
            scale = {4: 1.0, 7: 0.15}.get(mid, 0.6) if mid else 0.0
            v = (
                scale * pulse[k]
                + 0.002 * rng.standard_normal()
                + 0.05 * np.sin(2 * np.pi * 4.3 * t[k])
            )
            lines.append(f"{t[k]},{k},{mid},vertical,0,0,{v},")
    path = tmp_path / "field.csv"
    path.write_text("\n".join(lines))
    res = cli(
        "analyze",
        str(path),
        "--fs",
        "60",
        "--scene",
        "field_girder",
        "--plots",
        str(tmp_path / "p"),
    )
    assert res.code == 0, res.err
    assert {"spectrogram.png", "deflection.png"} <= {p.name for p in (tmp_path / "p").iterdir()}
    text = " ".join(res.out.split())
    assert "event at 12.0 s" in text and "31.2 mm (span/800): pass" in text


@pytest.mark.parametrize("channels", [1, 2])
def test_analyze_on_one_or_two_channels(cli, tmp_path, channels):
    """SSI-cov on one or two channels: 40 block rows give at most 39·channels model orders
    (one channel crashed with 'expected square matrix' when order 60 was asked of 39 rows):
    the free decay's first mode is found at its frequency; too short a record is one line."""
    y, _ = records(10.0, ambient=False)
    chans = [(j, "vertical") for j in range(channels)]
    path = tracks_csv(tmp_path / "tracks.csv", y[:, :channels], chans)
    res = cli("analyze", str(path), "--fs", "240", "--json")
    assert res.code == 0, res.err
    credible = [m for m in json.loads(res.out) if m["credible"]]
    assert any(abs(m["frequency_hz"] / FREQS[0] - 1) < 0.005 for m in credible)
    short = tracks_csv(tmp_path / "short.csv", y[:60, :channels], chans)
    bad = cli("analyze", str(short), "--fs", "240")
    assert bad.code == 2 and bad.err.startswith("error: ") and bad.err.count("\n") == 1


def test_every_dropped_channel_and_filled_gap_is_named(cli, tmp_path):
    """A dead channel (marker 4 lateral lost in every frame), one that never moves and a
    channel with two gaps: ``twin analyze`` says "16 of 18 channels", names the two left
    out and the gaps filled (before: "18 channels", 17 analysed, gaps silent); the
    modes are still found (9.799, 15.598, 30.999 Hz)."""
    y, _ = records(10.0, ambient=False)
    chans = [(j, a) for j in range(9) for a in ("lateral", "vertical")]
    y[:, 8] = np.nan
    y[:, 9] = 0.0
    y[100:104, 3] = np.nan
    y[500:503, 3] = np.nan
    path = tracks_csv(tmp_path / "tracks.csv", y, chans)
    res = cli("analyze", str(path), "--fs", "240")
    assert res.code == 0, res.err
    text = " ".join(res.out.split())
    assert "16 of 18 channels (mm)" in text
    assert "marker 4 lateral: 100% of its samples lost: not analysed" in text
    assert "marker 4 vertical: no motion at all: not analysed" in text
    assert "marker 1 vertical: 7 lost samples in 2 gaps filled linearly" in text
    assert "9.799" in text and "15.598" in text and "30.999" in text
