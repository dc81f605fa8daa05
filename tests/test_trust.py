"""Answers a user can trust: saturation has one definition, a layout that saturates is
refused, an axis without data has no score, and the modes called identified are real."""

from __future__ import annotations

import json

import numpy as np
import pytest

from twin.scene import load_scene, save_scene
from twin.scene.models import saturation_level_dn


def _brighter(name: str, factor: float, duration_s: float | None = None):
    sc = load_scene(name)
    ill = sc.illumination.model_copy(update={"radiance": sc.illumination.radiance * factor})
    update = {"illumination": ill}
    if duration_s is not None:
        update["load"] = sc.load.model_copy(update={"duration_s": duration_s})
    return sc.model_copy(update=update)


def test_saturation_level_is_full_well_or_full_scale_whichever_first():
    # default gain: the full well (13,500 e⁻ → 255 DN + 2 DN black) lies past full scale
    assert saturation_level_dn(13500, 255 / 13500, 2.0, 8) == 255
    # a low gain saturates at the full well: 13,500 × 0.015 + 2 = 204.5 → 204 (rounded)
    assert saturation_level_dn(13500, 0.015, 2.0, 8) == 204
    # 12 bits, gain 0.2: the full well's 13,500 × 0.2 + 2 = 2,702 DN comes before 4,095
    assert saturation_level_dn(13500, 0.2, 2.0, 12) == 2702


def test_sensor_planner_and_tracker_share_the_level():
    from twin.plan.brightness import marker_brightness
    from twin.render.sensor_model import SensorResponse
    from twin.tracking.rois import rois_from_scene
    from twin.tracking.track import track_scene_frames

    sc = load_scene("cc_truss")
    low_gain = sc.sensor.model_copy(update={"gain_dn_per_e": 0.015})
    sc = sc.model_copy(update={"sensor": low_gain})
    sensor = SensorResponse.from_scene(sc)
    assert sensor.saturation_dn == sc.sensor.saturation_dn == 204
    rng = np.random.default_rng(0)
    _, _, w, h = sc.sensor.roi_box
    frame = sensor.expose(np.full((h, w), 1e6, np.float32), 0.002, rng)
    assert frame.max() == frame.min() == 204  # the pixel stops at the full well
    # the tracker flags that level as saturated (not only 255)
    rois = rois_from_scene(sc)
    tracks = track_scene_frames(sc, [(0, frame)], rois)
    assert (tracks.flags & 2).all()
    # and the planner predicts it: the default cc_truss at this gain peaks below 204
    bright = marker_brightness(sc)
    assert all(b.saturation_dn == 204 for b in bright)


def test_planner_stops_down_instead_of_saturating(cli, tmp_path):
    out = tmp_path / "f300.toml"
    res = cli("plan", "cc_truss", "--focal-lengths-m", "0.3", "--write", str(out))
    assert res.code == 0, res.out
    planned = load_scene(out)
    from twin.plan.brightness import marker_brightness

    peaks = [b.peak_dn for b in marker_brightness(planned)]
    assert max(peaks) < 250 and not any(b.saturated for b in marker_brightness(planned))
    assert planned.lens.f_number == 22.0  # F/4 … F/16 saturate at f = 300 mm


def test_plan_names_saturation_and_exits_1(cli, tmp_path):
    path = save_scene(_brighter("cc_truss", 3000.0), tmp_path / "bright.toml")
    res = cli("plan", str(path))
    text = " ".join(res.out.split())
    assert res.code == 1
    assert "saturate" in text and "255-DN saturation level" in text
    assert "shorten camera.exposure_s" in text


def test_run_refuses_a_saturating_layout_and_scores_nothing_when_forced(cli, tmp_path):
    path = save_scene(_brighter("cc_truss", 3.0, duration_s=1.0), tmp_path / "hot.toml")
    refused = cli("run", str(path), "--out", str(tmp_path / "no"))
    assert refused.code == 2
    assert "saturate" in refused.err and "stop down to F/45" in " ".join(refused.err.split())
    assert not (tmp_path / "no").exists()
    out = tmp_path / "forced"
    res = cli("run", str(path), "--out", str(out), "--spp", "8", "--force")
    assert res.code == 0, res.err
    line = " ".join(res.out.split())
    assert "RMSE" not in line and "no displacement measured" in line
    summary = json.loads((out / "summary.json").read_text())
    for m in summary["markers"]:
        assert m["rmse_mm"] is None and m["rmse_px"] is None
        assert m["reason"] == "no valid sample: saturated in 240 of 240 frames"
    assert any("saturate" in p for p in summary["problems"])
    assert (
        sum(
            "no valid sample: saturated in 240 of 240 frames; no score" in p
            for p in summary["problems"]
        )
        == 9
    )
    html = (out / "report.html").read_text()
    assert "no displacement measured" in html and "0.0000" not in html


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The main job on the default scene (10 s, 240 fps, 18 corner cubes, 64 spp)."""
    from twin.jobs.main import run_scene

    out = tmp_path_factory.mktemp("default") / "run"
    return run_scene(load_scene("dual_side_truss"), out), out


def test_default_scene_identifies_the_first_vertical_and_lateral_modes(default_run):
    summary, out = default_run
    fe = summary.fe_modes
    first = {kind: next(m for m in fe if m.kind == kind) for kind in ("vertical", "lateral")}
    for kind, mode in first.items():
        match = [
            m
            for m in summary.modes
            if m.fe_kind == kind and abs(m.fe_frequency_hz - mode.frequency_hz) < 1e-9
        ]
        assert match, f"first {kind} FE mode ({mode.frequency_hz:.2f} Hz) not identified"
        assert abs(match[0].frequency_hz / mode.frequency_hz - 1) < 0.01
        assert match[0].mac >= 0.95
    # every mode called credible is a structural mode: within 3 % of its FE mode, MAC ≥ 0.9
    for m in summary.modes:
        assert abs(m.frequency_hz / m.fe_frequency_hz - 1) < 0.03, m
        assert m.mac >= 0.9, m
    assert all(not m.credible and m.reason for m in summary.other_poles)
    data = json.loads((out / "summary.json").read_text())
    assert len(data["modes"]) == len(summary.modes) and "other_poles" in data


def test_analyze_gives_the_pipelines_modes(cli, default_run):
    summary, out = default_run
    res = cli(
        "analyze",
        str(out / "tracks.csv"),
        "--fs",
        "240",
        "--scene",
        str(out / "scene.toml"),
        "--json",
    )
    assert res.code == 0, res.err
    credible = [m for m in json.loads(res.out) if m["credible"]]
    assert len(credible) == len(summary.modes)
    # tracks.csv rounds to 10 nm: each mode moves within its own scatter over the stable
    # poles (the weakest, 94.5 Hz with 10 poles, by 0.22 Hz against a 0.13 Hz std)
    for a, b in zip(credible, summary.modes, strict=True):
        tolerance = max(0.002 * b.frequency_hz, 2 * b.frequency_std_hz)
        assert abs(a["frequency_hz"] - b.frequency_hz) <= tolerance


def test_report_verdict_comes_first(default_run):
    summary, out = default_run
    html = (out / "report.html").read_text()
    verdict = html.index("class='verdict'")
    assert verdict < html.index("<h2>")  # above every section
    worst = summary.worst()
    assert f"worst: marker {worst.marker}, {worst.axis}" in html
    assert "Depth of field" in html and "Overlapping ROIs" in html and "Saturation" in html
    assert "φ at θ px" in html and "Eq. (3.5)&#x27;s diameter is the full support" in html


def test_render_warns_of_saturation(cli, tmp_path):
    path = save_scene(_brighter("cc_truss", 3.0, duration_s=0.6), tmp_path / "hot.toml")
    out = tmp_path / "frames"
    res = cli("render", str(path), "--out", str(out), "--frames", "0:2", "--spp", "4")
    assert res.code == 0, res.err
    assert "reach the sensor's 255-DN saturation level" in " ".join(res.out.split())
    meta = json.loads((out / "render.json").read_text())
    assert meta["saturation_dn"] == 255 and all(m["saturated"] for m in meta["markers"])
    # the default scene does not saturate: no warning
    ok = cli("render", "cc_truss", "--out", str(tmp_path / "ok"), "--frames", "0:2", "--spp", "4")
    assert ok.code == 0 and "saturation" not in ok.out
