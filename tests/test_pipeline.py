"""The main job end to end on a short record: every output exists and tells the truth."""

from __future__ import annotations

import json

import pytest

from twin.scene import load_scene, save_scene


def test_run_writes_summary_and_report(cli, tmp_path):
    sc = load_scene("cc_truss")
    sc = sc.model_copy(update={"load": sc.load.model_copy(update={"duration_s": 3.0})})
    scene = save_scene(sc, tmp_path / "short.toml")
    out = tmp_path / "run"
    res = cli("run", str(scene), "--out", str(out), "--spp", "16", "--sample-every", "240")
    assert res.code == 0, res.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 720 and len(summary["markers"]) == 18
    assert {"rmse_mm", "max_error_mm", "bias_mm"} <= set(summary["markers"][0])
    assert max(m["rmse_mm"] for m in summary["markers"]) < 0.02
    vertical = [m for m in summary["modes"] if m["fe_kind"] == "vertical" and m["mac"] > 0.95]
    assert vertical and abs(vertical[0]["frequency_hz"] / vertical[0]["fe_frequency_hz"] - 1) < 0.01
    # one chord of markers, an oblique tap: the first lateral mode too, and nothing called
    # credible that is not a structural mode
    lateral = [m for m in summary["modes"] if m["fe_kind"] == "lateral" and m["mac"] > 0.95]
    assert lateral and abs(lateral[0]["frequency_hz"] / lateral[0]["fe_frequency_hz"] - 1) < 0.01
    for m in summary["modes"]:
        assert m["credible"] and abs(m["frequency_hz"] / m["fe_frequency_hz"] - 1) < 0.03
        assert m["mac"] >= 0.9
    assert summary["optics"]["all_in_depth_of_field"]
    # the same modes and the tracks as Universal File Format (twin.analysis.uff)
    from twin.analysis.uff import read_uff_tracks
    from twin.scene.modal_file import read_modal_file

    modes = read_modal_file(out / "modes.uff")
    assert list(modes.frequencies_hz) == pytest.approx(
        [m["frequency_hz"] for m in summary["modes"]], rel=5e-6
    )
    assert sorted(int(n) for n in modes.node_names) == sorted(m.id for m in sc.markers)
    data, _, fs, unit, _ = read_uff_tracks(out / "tracks.uff")
    assert data.shape == (720, 2 * len(sc.markers)) and unit == "m" and abs(fs / 240 - 1) < 1e-5
    html = (out / "report.html").read_text()
    assert html.startswith("<!doctype html>") and html.count("data:image/png;base64,") >= 5
    assert sorted(p.name for p in (out / "frames").iterdir()) == [
        "frame_000000.png",
        "frame_000240.png",
        "frame_000480.png",
    ]


def test_unmeasurable_scene_is_refused_before_rendering(cli, tmp_path):
    out = tmp_path / "led"
    res = cli("run", "led_truss", "--out", str(out))
    line = " ".join(res.err.split())
    assert res.code == 2
    expected = (
        "cannot be measured: marker 1 at 7.31 m is blurred by 29.2 px, beyond the "
        "permissible 22 px: raise lens.permissible_blur_px to 30"
    )
    assert expected in line
    assert not out.exists()
    assert "--force" in cli("run", "--help").out
    sc = load_scene("dual_side_truss")
    moved = list(sc.markers)
    moved[2] = moved[2].model_copy(update={"attach_m": (0.025, 0.3, 7.85)})  # next to 1
    save_scene(sc.model_copy(update={"markers": tuple(moved)}), tmp_path / "clash.toml")
    from twin.plan.checks import measurability_problems

    problems = measurability_problems(load_scene(tmp_path / "clash.toml"))
    assert any("overlap" in p and "offset one of them laterally" in p for p in problems)


def test_one_optical_layout_per_run(tmp_path, monkeypatch):
    """``twin run`` computes the scene's optical layout (per-marker projection, camera
    model, mirror chains) once and passes it to the checks, the renderer, the ROIs, the
    conversion, the scores and the 3-D view: every module's reference to the three
    builders is wrapped by a counter, with the background figures and the frame workers
    kept in this process so that nothing escapes the count."""
    import sys

    import twin.jobs.background as background
    import twin.optics.layout as layout_mod
    import twin.optics.view as view_mod
    from twin.jobs.main import run_scene
    from twin.render.params import RenderParams

    counts = {"scene_layout": 0, "camera_model": 0, "mirror_chain": 0}

    def counted(name, fn):
        def wrapper(*args, **kwargs):
            counts[name] += 1
            return fn(*args, **kwargs)

        return wrapper

    originals = {
        "scene_layout": layout_mod.scene_layout,
        "camera_model": view_mod.camera_model,
        "mirror_chain": view_mod.mirror_chain,
    }
    for mod in [m for n, m in sys.modules.items() if n.startswith("twin")]:
        for name, fn in originals.items():
            if getattr(mod, name, None) is fn:
                monkeypatch.setattr(mod, name, counted(name, fn))
    monkeypatch.setattr(background, "children_pay", lambda: False)
    monkeypatch.setenv("TWIN_FRAME_WORKERS", "1")
    sc = load_scene("dual_side_truss")
    sc = sc.model_copy(update={"load": sc.load.model_copy(update={"duration_s": 1.0})})
    run_scene(sc, tmp_path / "run", RenderParams(spp=4), sample_every=240)
    assert counts == {"scene_layout": 1, "camera_model": 1, "mirror_chain": len(sc.markers)}
